"""Benchmark: training-set capture, in views per second, of primitives and of meshes side by side.

Captures `--samples-per-object` views of each of eight objects (default
500: 4 000 views) from nothing (a fresh folder: a capture resumes from the
chunks it finds), three ways in this process with the same seed and
workers (default every core), one after the other in each of `--repeats`
rounds (the medians are printed, so that a change in the machine's load
falls on all three alike):

* primitives: the built-in catalogue's boxes and cylinder;
* meshes: the same eight objects as Gazebo scans (`tests/model_folders.py`
  `scan_folders`: DAE meshes of about 500 faces, a 1024-pixel photographic
  texture, a rough underside) imported by `import-models` (OBJ + a texture
  of at most 512 pixels a side);
* hand-written: the imported meshes in a catalogue written by hand whose
  `texture_image` is each scan's photo at 2048 pixels a side, as a user
  pointing at a scanner's output would write it.

It prints the seconds per view of each and the ratios to the primitives'
(issue 19 asks for at most 1.5); with `--workers 1` also the CPU time per
view, which a busy machine disturbs far less than the wall clock. The original exercise took 5 to 10 s per
view. The primitives' capture is kept in `--out` (default out/bench/capture,
replaced), where bench/train.py trains on it.

`--against DIR`: each capture is also made by another checkout's `capture`
(DIR holds its `workbook` package renamed `workbook_main`, as for
bench/perception.py: `git archive main workbook | tar -x -C DIR && mv
DIR/workbook DIR/workbook_main`), right after ours in every round, with
the same seed and workers; it prints theirs / ours per catalogue and fails
(exit status 1) unless both captures hold the same data (the manifests'
`data_hash`), or unless `--data-changed` says that the other checkout
captures other data on purpose (as main before CAPTURE_VERSION 9 does: it
drew the table, and settled each view for its full 0.25 s); the captures'
data hashes are printed either way.

    python bench/capture.py [--samples-per-object N] [--repeats R] [--workers W] [--out DIR]
                            [--against DIR [--data-changed]] [--json]
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

from PIL import Image

from workbook import quick
from workbook.learning import capture
from workbook.jobs import import_models

OUT = "out/bench/capture"
BIG_TEXTURE = 2048   # pixels a side of the hand-written entries' textures
HELPER = Path(__file__).resolve().parent.parent / "tests" / "model_folders.py"


def scan_folders(root: Path) -> list:
    """The eight scan-like Gazebo folders the tests make (tests/model_folders.py), written under `root`."""
    spec = importlib.util.spec_from_file_location("model_folders", HELPER)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.scan_folders(root)


def hand_written(imported: Path, folders: list, target: Path) -> Path:
    """A catalogue like the imported one (`imported`) whose textures are the
    scans' photos scaled up to BIG_TEXTURE pixels (absolute paths)."""
    text = imported.read_text()
    target.parent.mkdir(parents=True, exist_ok=True)
    for folder in folders:
        name = folder.name
        photo = next(p for p in folder.rglob(f"{name}.png"))
        big = target.parent / f"{name}-{BIG_TEXTURE}.png"
        with Image.open(photo) as image:
            image.convert("RGB").resize((BIG_TEXTURE, BIG_TEXTURE), Image.BICUBIC).save(big)
        text = text.replace(f"texture_image: {name}/{name}.png", f"texture_image: {big}")
        text = text.replace(f"mesh: {name}/{name}.obj", f"mesh: {imported.parent / name / (name + '.obj')}")
    target.write_text(text)
    return target


def their_capture(folder: str):
    """The `capture` of the package `workbook_main` in `folder` (see --against)."""
    sys.path.insert(0, str(Path(folder).resolve()))
    return importlib.import_module("workbook_main.learning").capture


def timed_capture(out: Path, samples: int, catalogue, workers: int, progress: bool, how=capture) -> dict:
    """Capture into `out` (fresh); returns the manifest with `seconds` and
    `seconds_per_view` (wall clock) and `cpu_per_view` (this process's CPU
    time: the whole capture's with one worker, which joblib runs here, so
    other programs on the machine hardly change it)."""
    t0, c0 = time.perf_counter(), time.process_time()
    manifest = how(out, samples_per_object=samples, seed=0, catalogue=catalogue, workers=workers,
                   progress=progress)
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    views = max(manifest["views"] + manifest["missed"], 1)
    return {**manifest, "seconds": seconds, "seconds_per_view": seconds / views, "cpu_per_view": cpu / views}


def measure(tmp: Path, fresh: Path, args, theirs) -> tuple:
    """(imported manifest, our runs, their runs): each catalogue captured
    `args.repeats` times (ours, then theirs if given), medians per catalogue."""
    n, show = args.samples_per_object, not args.json
    folders = scan_folders(tmp / "models")
    imported = import_models(folders, tmp / "mesh" / "catalogue.yaml")
    written = hand_written(tmp / "mesh" / "catalogue.yaml", folders, tmp / "hand" / "catalogue.yaml")
    timed_capture(tmp / "warm-up", 1, None, args.workers, False)   # the first capture pays for imports
    if theirs:
        timed_capture(tmp / "warm-up-theirs", 1, None, args.workers, False, theirs)
    catalogues = {"primitives": None, "meshes": tmp / "mesh" / "catalogue.yaml", "hand_written": written}
    rounds = {k: [] for k in catalogues}
    their_rounds = {k: [] for k in catalogues}
    for _ in range(max(args.repeats, 1)):
        for k, catalogue in catalogues.items():
            folder = fresh if k == "primitives" else tmp / f"cap-{k}"
            shutil.rmtree(folder, ignore_errors=True)
            rounds[k].append(timed_capture(folder, n, catalogue, args.workers, show))
            if theirs:
                shutil.rmtree(tmp / "cap-theirs", ignore_errors=True)
                their_rounds[k].append(timed_capture(tmp / "cap-theirs", n, catalogue, args.workers, show, theirs))
    runs, their_runs = ({k: {**v[0], **{key: statistics.median(m[key] for m in v)
                                        for key in ("seconds", "seconds_per_view", "cpu_per_view")}}
                         for k, v in rs.items() if v} for rs in (rounds, their_rounds))
    return imported, runs, their_runs


def summary(args, out: Path, imported: dict, runs: dict, their_runs: dict) -> dict:
    """The benchmark's result: per catalogue, and theirs / ours with --against."""
    base, base_cpu = runs["primitives"]["seconds_per_view"], runs["primitives"]["cpu_per_view"]
    one = args.workers == 1   # only then is the capture's CPU time this process's
    result = {"benchmark": "capture", "samples_per_object": args.samples_per_object,
              "repeats": max(args.repeats, 1), "out": str(out), "workers": args.workers,
              "mesh_faces": [o["faces"] for o in imported["objects"]],
              "mesh_textures": [o["texture"] for o in imported["objects"]], "hand_written_texture": BIG_TEXTURE,
              **{k: {"views": r["views"], "missed": r["missed"], "seconds": round(r["seconds"], 1),
                     "views_per_second": round(r["views"] / r["seconds"], 1),
                     "ms_per_view": round(1000 * r["seconds_per_view"], 2),
                     "ratio": round(r["seconds_per_view"] / base, 2),
                     "cpu_ms_per_view": round(1000 * r["cpu_per_view"], 2) if one else None,
                     "cpu_ratio": round(r["cpu_per_view"] / base_cpu, 2) if one else None} for k, r in runs.items()}}
    if their_runs:
        result["against"] = {k: {"ours_views_per_second": result[k]["views_per_second"],
                                 "theirs_views_per_second": round(t["views"] / t["seconds"], 1),
                                 "theirs_over_ours": round(t["seconds_per_view"] / runs[k]["seconds_per_view"], 2),
                                 "cpu_theirs_over_ours": round(t["cpu_per_view"] / runs[k]["cpu_per_view"], 2)
                                 if one else None,
                                 "same_data": t["data_hash"] == runs[k]["data_hash"],
                                 "data_hash": runs[k]["data_hash"], "theirs_data_hash": t["data_hash"]}
                             for k, t in their_runs.items()}
    return result


def show(result: dict, against: str | None):
    one = result["workers"] == 1
    for k in ("primitives", "meshes", "hand_written"):
        r = result[k]
        print(f"{k:>12}: {r['views']} views in {r['seconds']} s, {r['views_per_second']} views/s, "
              f"{r['ms_per_view']} ms/view, {r['ratio']:.2f}x the primitives' ({r['missed']} found nothing)"
              + (f"; CPU {r['cpu_ms_per_view']} ms/view, {r['cpu_ratio']:.2f}x" if one else ""))
    print(f"(meshes of {min(result['mesh_faces'])}-{max(result['mesh_faces'])} faces; issue 19 asks for at most "
          f"1.5x; the original took 5-10 s per view; the primitives' capture is kept in {result['out']})")
    for k, a in result.get("against", {}).items():
        print(f"{k:>12}: ours {a['ours_views_per_second']} views/s, {against} "
              f"{a['theirs_views_per_second']} views/s, theirs / ours {a['theirs_over_ours']}x"
              + (f" (CPU {a['cpu_theirs_over_ours']}x)" if one else "")
              + ("; the same data" if a["same_data"] else
                 f"; other data (ours {a['data_hash']}, theirs {a['theirs_data_hash']})"))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples-per-object", type=int, default=20 if quick() else 500)
    parser.add_argument("--repeats", type=int, default=1, help="rounds of the three captures (default 1)")
    parser.add_argument("--workers", type=int, default=-1, help="processes (default: one per core)")
    parser.add_argument("--out", default=OUT, help=f"where the primitives' capture is kept (default {OUT})")
    parser.add_argument("--against", metavar="DIR", help="also capture with the package workbook_main in DIR")
    parser.add_argument("--data-changed", action="store_true",
                        help="with --against: the other checkout captures other data on purpose; report it, do not fail")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    theirs = their_capture(args.against) if args.against else None
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fresh = Path(tempfile.mkdtemp(prefix=".capture-", dir=out.parent))   # beside out: renamed into place
    try:
        with tempfile.TemporaryDirectory(prefix="capture-bench-") as tmp:
            imported, runs, their_runs = measure(Path(tmp), fresh, args, theirs)
    except BaseException:
        shutil.rmtree(fresh, ignore_errors=True)
        raise
    shutil.rmtree(out, ignore_errors=True)
    fresh.rename(out)
    result = summary(args, out, imported, runs, their_runs)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        show(result, args.against)
    return verdict(result, args.data_changed)


def verdict(result: dict, data_changed: bool) -> int:
    """The exit status of a run whose summary is `result`: 1 (saying why) if
    an --against capture holds other data and `data_changed` does not say it
    should, else 0."""
    if not data_changed and not all(a["same_data"] for a in result.get("against", {}).values()):
        print("bench/capture.py: the two checkouts' captures hold different data", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
