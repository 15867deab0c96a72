"""`make evaluate`: run the evaluations whose figures the README quotes and
write them, with the commit, the machine and the date, to one report file.

    python .ci/evaluate.py [--out out/evaluation] [--only NAME ...] [--resume | --refigure]

Each evaluation is a command a user can type (`python -m workbook ... --json`),
run one after another in its own process (the machine is shared: the
commands' own workers are the parallelism); its whole JSON output is kept
beside the report (NAME.json). The report, `report.json` in --out, holds for
each evaluation the command, its figures (`figures`, the numbers the README
states, with each clutter family's CI slice and each 50-scene rate's
hold-out tolerance) and its seconds; its header holds the commit (and
whether the tree was clean), the processor, the core count, the pinned
libraries' versions and the UTC date. A failed command is recorded with its
exit status and last error line, and the others still run. `--resume` keeps
what a report already holds and runs the rest (each evaluation added names
its own commit and date); `--refigure` runs nothing and takes the figures
again from the kept outputs. The committed report is
docs/evaluation/report.json (docs/evaluation.md says how it is renewed).
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SEEDS = (0, 1, 2)
SLICES = {"spread": 6, "close": 8}   # each clutter family's CI slice: its first scenes (tests/test_clutter.py)
sys.path.insert(0, str(ROOT))        # the package of this checkout, for its figures' rules


def holdout_tolerance(records, counted, hit, resamples: int = 2000) -> float:
    """The tolerance (percentage points) a run on another 50 scenes should land within: three standard
    deviations of the rate (hits among the counted records) over `resamples` resamplings of the run's
    scenes with replacement (a generator seeded 0), rounded up to half a point. Resampling whole scenes
    keeps what the objects of one scene share (their neighbours, their light)."""
    import numpy as np
    scenes = sorted({r["scene"] for r in records})
    index = {s: k for k, s in enumerate(scenes)}
    counts, hits = np.zeros(len(scenes)), np.zeros(len(scenes))
    for r in records:
        if counted(r):
            counts[index[r["scene"]]] += 1
            hits[index[r["scene"]]] += bool(hit(r))
    draws = np.random.default_rng(0).integers(len(scenes), size=(resamples, len(scenes)))
    rates = hits[draws].sum(axis=1) / np.maximum(counts[draws].sum(axis=1), 1)
    return float(np.ceil(2 * 3 * 100 * rates.std()) / 2)


def well_visible(out: dict) -> dict:
    """`clutter`'s figures: objects at least half visible, labelled right, and pick poses within 2 cm;
    the hold-out tolerance of the first."""
    row = next(r for r in out["rows"] if r.get("summary"))
    pick = out["pick_pose"]
    return {"objects": row["objects"], "correct": row["correct"], "accuracy": row["accuracy"],
            "pick_within_2cm": pick["within"], "pick_objects": pick["objects"], "pick_share": pick["share"],
            "holdout_tolerance_points": holdout_tolerance(out["records"], lambda r: r["visible"] >= 0.5,
                                                          lambda r: r["correct"])}


def picks(out: dict) -> dict:
    """`run --clutter`'s figures: placed of the recognised and pickable, and what the picks disturbed; and
    the same figures of the family's CI slice (its first SLICES[family] scenes, whose records are the
    same whichever run they are part of), by the package's own rule (jobs.pick_figures)."""
    from workbook.jobs import pick_figures
    keys = ("objects", "recognised", "pickable", "placed", "rate", "knocked_off", "picks_knocking_a_neighbour_off",
            "picks_toppling_a_neighbour")
    first = SLICES[out["family"]]
    if len({r["scene"] for r in out["records"]}) != out["scenes"]:
        raise ValueError("the run's records do not cover its scenes")
    return {**{k: out[k] for k in keys},
            "holdout_tolerance_points": holdout_tolerance(out["records"], lambda r: r["recognised"] and r["pickable"],
                                                          lambda r: r["placed"]),
            "slice": {"scenes": first, **pick_figures([r for r in out["records"] if r["scene"] < first])}}


def worlds(out: dict) -> dict:
    """`run --world`'s figures: each world's placed of requested and knocked off, and the totals."""
    per = {r["world"]: {"placed": r["placed_correctly"], "requested": r["requested"],
                        "knocked_off": len(r["knocked_off"]), "not_found": len(r["not_found"])} for r in out["worlds"]}
    total = out["total"]
    return {"worlds": per, "placed": total["placed_correctly"], "requested": total["requested"],
            "knocked_off": total["knocked_off"], "max_penetration_m": total["max_penetration_m"]}


def evaluations(out: Path) -> dict:
    """name -> (workbook command line, the function that takes its figures from its JSON)."""
    steps = {}
    for family in ("spread", "close"):
        steps[f"recognition_{family}_50"] = (["clutter", "--scenes", "50", "--family", family,
                                              "--png", str(out / f"clutter_{family}.png")], well_visible)
        steps[f"pick_and_place_{family}_50"] = (["run", "--clutter", "50", "--family", family,
                                                 "--out", str(out / f"picks_{family}")], picks)
    steps["challenge"] = (["run", "--world", "challenge", "--out", str(out / "challenge")], worlds)
    for seed in SEEDS:
        steps[f"worlds_1_3_seed_{seed}"] = (["run", "--world", "all", "--seed", str(seed),
                                             "--out", str(out / f"worlds_seed{seed}")], worlds)
    return steps


def imported_scans(out: Path, env: dict) -> dict:
    """The imported scans end to end (tests/test_import_scans.py's path): scan-like model folders
    imported, captured (100 views an object), trained, and run in worlds 1-3."""
    scans = out / "scans"
    subprocess.run([sys.executable, str(ROOT / "tests" / "model_folders.py"), str(scans / "models")], check=True,
                   env=env, cwd=ROOT)
    catalogue = scans / "catalogue.yaml"
    figures = {}
    for args in (["import-models", *map(str, sorted((scans / "models").iterdir())), "--out", str(catalogue)],
                 ["capture", "--catalogue", str(catalogue), "--samples-per-object", "100", "--out",
                  str(scans / "capture")],
                 ["train", "--catalogue", str(catalogue), "--data", str(scans / "capture"), "--out",
                  str(scans / "model.skops"), "--report", str(scans / "train")],
                 ["run", "--world", "all", "--catalogue", str(catalogue), "--model", str(scans / "model.skops"),
                  "--out", str(scans / "run")]):
        result = workbook(args, env)
        if args[0] == "train":
            figures["cv_accuracy"] = result["cv"]["mean"]
        if args[0] == "run":
            figures.update(worlds(result))
    return figures


def workbook(args, env: dict) -> dict:
    """Run `python -m workbook ARGS --json`; its JSON, or RuntimeError with its last error line."""
    done = subprocess.run([sys.executable, "-m", "workbook", *args, "--json"], capture_output=True, text=True,
                          env=env, cwd=ROOT)
    if done.returncode != 0:
        errors = [line for line in done.stderr.splitlines() if line.strip()]
        raise RuntimeError(f"exit {done.returncode}: {errors[-1] if errors else 'no message'}")
    return json.loads(done.stdout)


def kept(result: dict, path: Path) -> dict:
    """`result` (a command's whole JSON, its records included), also written to `path`, so that two runs
    can be compared record by record afterwards."""
    path.write_text(json.dumps(result, indent=1) + "\n")
    return result


def header() -> dict:
    """The commit, the machine and the date the report is of."""
    def git(*args):
        return subprocess.run(["git", *args], capture_output=True, text=True, cwd=ROOT).stdout.strip()
    processor = platform.processor()
    try:
        processor = next(line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                         if line.startswith("model name")) or processor
    except (OSError, StopIteration):
        pass
    from importlib.metadata import version
    return {"commit": git("rev-parse", "HEAD"), "clean": git("status", "--porcelain") == "",
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "machine": {"processor": processor, "cores": os.cpu_count(), "system": platform.platform(),
                        "python": platform.python_version()},
            "versions": {p: version(p) for p in ("numpy", "scipy", "scikit-learn", "skops", "open3d", "pybullet")}}


def write_report(report: dict, out: Path) -> None:
    with tempfile.NamedTemporaryFile("w", dir=out, delete=False, suffix=".tmp") as tmp:
        json.dump(report, tmp, indent=2)
        tmp.write("\n")
    os.replace(tmp.name, out / "report.json")


def refigure(out: Path) -> int:
    """Take each evaluation's figures again from the command output kept beside the report (nothing is
    run again: the header still names the commit, machine and date of the measurement), with this
    checkout's rules; the report says which commit took them ("figured_at")."""
    report = json.loads((out / "report.json").read_text())
    for name, (_, figures) in evaluations(out).items():
        kept_file = out / f"{name}.json"
        if name in report["evaluations"] and kept_file.exists():
            report["evaluations"][name]["figures"] = figures(json.loads(kept_file.read_text()))
    report["figured_at"] = header()["commit"]
    write_report(report, out)
    print(out / "report.json")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="run the README's evaluations; write one report")
    parser.add_argument("--out", default=str(ROOT / "out" / "evaluation"), help="folder for the report and outputs")
    parser.add_argument("--only", nargs="*", default=None, help="run only these evaluations (names as in the report)")
    parser.add_argument("--refigure", action="store_true",
                        help="run nothing: take the figures again from the outputs kept in --out")
    parser.add_argument("--resume", action="store_true",
                        help="keep the evaluations the report in --out already holds; run the others")
    args = parser.parse_args(argv)
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    if args.refigure:
        return refigure(out)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("WORKBOOK_QUICK", None)   # the README's figures are full mode's
    steps = {name: (lambda a=a, f=f, name=name: f(kept(workbook(a, env), out / f"{name}.json")),
                    ["python", "-m", "workbook", *a, "--json"])
             for name, (a, f) in evaluations(out).items()}
    steps["imported_scans_worlds_1_3"] = (lambda: imported_scans(out, env), ["(see imported_scans)"])
    now = header()
    report = {**now, "evaluations": {}}
    if args.resume and (out / "report.json").exists():   # each evaluation added names its own commit and date
        report = json.loads((out / "report.json").read_text())
    for name, (run, command) in steps.items():
        if args.only is not None and name not in args.only or "figures" in report["evaluations"].get(name, {}):
            continue
        print(f"{name}: {' '.join(command)}", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        try:
            entry = {"figures": run()}
        except (RuntimeError, subprocess.CalledProcessError, KeyError, ValueError) as exc:
            entry = {"error": str(exc)}
        entry.update(command=" ".join(command), seconds=round(time.perf_counter() - t0, 1))
        if now["commit"] != report["commit"] or now["date"][:10] != report["date"][:10]:
            entry.update(commit=now["commit"], clean=now["clean"], date=now["date"])
        report["evaluations"][name] = entry
        write_report(report, out)   # after each step
        print(f"  {json.dumps(entry.get('figures', entry.get('error')))}", file=sys.stderr, flush=True)
    print(out / "report.json")
    return 1 if any("error" in e for e in report["evaluations"].values()) else 0


if __name__ == "__main__":
    sys.exit(main())
