"""The sentences that quote the committed evaluation, and its docs page, made from its report.

    python .ci/evaluation_page.py [docs/evaluation/report.json] > docs/evaluation.md

`sentences(report)` are the README's figures, word for word; `page(report)` is
docs/evaluation.md. tests/test_evaluation.py checks that the README holds each
sentence and that the page is this one, so that no quoted figure can drift
from the measurement it comes from.
"""
from __future__ import annotations

import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REPORT = ROOT / "docs" / "evaluation" / "report.json"


def _pct(rate: float) -> str:
    return f"{100 * rate:.1f}%"


def _measured(report: dict, name: str) -> dict | None:
    """The figures of evaluation `name`, or None if the report has none (not run, or failed)."""
    return report["evaluations"].get(name, {}).get("figures")


def _recognition(rec: dict) -> str:
    sp, cl = rec["spread"], rec["close"]
    return (f"On the 50 scenes of clutter series 0, {sp['correct']} of the {sp['objects']} objects at least half "
            f"visible are labelled right in the spread family ({_pct(sp['accuracy'])}) and {cl['correct']} of "
            f"{cl['objects']} in the close family ({_pct(cl['accuracy'])}).")


def _picks(pick: dict) -> str:
    sp, cl = pick["spread"], pick["close"]
    return (f"Pick-and-place on the same scenes places {sp['placed']} of the {sp['pickable']} recognised objects "
            f"within reach in the spread family ({_pct(sp['rate'])}) and {cl['placed']} of {cl['pickable']} in "
            f"the close family ({_pct(cl['rate'])}); {sp['picks_knocking_a_neighbour_off']} and "
            f"{cl['picks_knocking_a_neighbour_off']} picks knocked a neighbour off the table, "
            f"{sp['picks_toppling_a_neighbour']} and {cl['picks_toppling_a_neighbour']} toppled one.")


def _slice(family: str, s: dict) -> str:
    return (f"CI runs the {family} family's first {s['scenes']} scenes and asserts their figures within one "
            f"object: {s['placed']} of {s['pickable']} placed; objects knocked off the table: {s['knocked_off']}; "
            f"picks knocking a neighbour off: {s['picks_knocking_a_neighbour_off']}; picks toppling one: "
            f"{s['picks_toppling_a_neighbour']}.")


def _tolerance(family: str, rec: dict, pick: dict) -> str:
    return (f"A run on another 50 scenes of the {family} family should land within "
            f"{rec['holdout_tolerance_points']} percentage points of its recognition rate and "
            f"{pick['holdout_tolerance_points']} of its pick-and-place rate (three standard deviations of each "
            f"rate over the scenes).")


def _worlds(worlds: list, challenge: dict, scans: dict) -> str:
    placed = ", ".join("{placed} of {requested}".format(**w) for w in worlds)
    knocked = ", ".join(str(w["knocked_off"]) for w in worlds)
    return (f"Worlds 1 to 3 place {placed} of the requested objects with seeds 0, 1 and 2 ({knocked} knocked "
            f"off the table); the challenge world places {challenge['placed']} of {challenge['requested']}; the "
            f"imported scans, cross-validated at {scans['cv_accuracy']:.3f}, place {scans['placed']} of "
            f"{scans['requested']} in worlds 1 to 3.")


def sentences(report: dict) -> list:
    """The README's sentences quoting the report, each a figure as measured; a sentence whose
    evaluations the report does not hold is left out (see `unmeasured`)."""
    def get(*names):
        figures = [_measured(report, n) for n in names]
        return None if any(f is None for f in figures) else figures
    out = []
    rec, pick = get("recognition_spread_50", "recognition_close_50"), get("pick_and_place_spread_50",
                                                                           "pick_and_place_close_50")
    if rec:
        out.append(_recognition(dict(zip(("spread", "close"), rec))))
    if pick:
        out.append(_picks(dict(zip(("spread", "close"), pick))))
    for family in ("spread", "close"):
        both = get(f"recognition_{family}_50", f"pick_and_place_{family}_50")
        if both:
            out += [_slice(family, both[1]["slice"]), _tolerance(family, *both)]
    rest = get("worlds_1_3_seed_0", "worlds_1_3_seed_1", "worlds_1_3_seed_2", "challenge",
               "imported_scans_worlds_1_3")
    if rest:
        out.append(_worlds(rest[:3], *rest[3:]))
    machine = report["machine"]
    commits = list(dict.fromkeys([report["commit"][:7]] + [e["commit"][:7] for e in report["evaluations"].values()
                                                            if "commit" in e]))   # --resume adds its own
    at = f"commit {commits[0]}" if len(commits) == 1 else f"commits {', '.join(commits[:-1])} and {commits[-1]}"
    out.append(f"These figures are those of docs/evaluation/report.json (`make evaluate` at {at}, on "
               f"{machine['cores']} cores of an {machine['processor']}, {report['date'][:10]}).")
    return out


def unmeasured(report: dict, names) -> list:
    """Of the evaluations `names`, those the report holds no figures of."""
    return [n for n in names if _measured(report, n) is None]


def page(report: dict, names) -> str:
    """docs/evaluation.md: what `make evaluate` measured (of the evaluations `names`), the sentences the
    README quotes, and each evaluation's command, figures and time."""
    lines = ["# The evaluation", "",
             "`make evaluate` (`.ci/evaluate.py`) runs, one after another in full mode, the commands whose",
             "figures the README quotes, and writes their figures with the commit, the machine and the date",
             "to one report. The committed one is `docs/evaluation/report.json`; this page is made from it",
             "(`python .ci/evaluation_page.py > docs/evaluation.md`), and `tests/test_evaluation.py` checks",
             "that this page and every figure the README quotes agree with it. To measure again:", "",
             "```sh", "make evaluate",
             "cp out/evaluation/report.json docs/evaluation/report.json",
             "python .ci/evaluation_page.py > docs/evaluation.md",
             "```", "",
             "then change the README's sentences to the new ones below, and commit the three.", "",
             "## What the README says", ""]
    lines += [f"* {s}" for s in sentences(report)]
    missing = unmeasured(report, names)
    if missing:
        lines += ["", "Not measured in this report (not run, or failed): " + ", ".join(f"`{n}`" for n in missing)
                  + ". Their figures in these pages are not yet a committed measurement."]
    lines += ["", "## Runs that agree", "",
              "A clutter scene's records do not depend on the run it is part of: the same on 1 worker, 2",
              "workers and a Dask local cluster, and after another scene in one process under another hash",
              "seed on a core shared with a busy process (`tests/test_clutter.py`).",
              "Deciding which objects are pickable does not change the picks that follow (it runs on a copy",
              "of the robot in a PyBullet client of its own; on the scene's own robot it once moved close",
              "scene 2's sticky notes off the table: `tests/test_clutter.py`). A CI slice's records are the",
              "same as those scenes' in the 50-scene run, so its figures are taken from that run's records.",
              "", "A spread run on 2026-12-23 that once differed from two later runs in 8 of its 50 scenes did",
              "not show a run depending on anything: it ran the code of 3389e11, main before that afternoon's",
              "merges, and a 50-scene run at 3389e11 differs from one at the later runs' code",
              "(6a6f8c2) in exactly 8 scenes (its records are lost, so the match is by count). A run now refuses",
              "to go on, in one line, when the package's files change on disk under it or a worker runs other",
              "code than the process that started it (`tests/test_run_same_code.py`)."]
    lines += ["", "## Each evaluation", "",
              f"Commit `{report['commit']}`{'' if report.get('clean') else ' (with changes not committed)'}, "
              f"{report['machine']['processor']}, {report['machine']['cores']} cores, "
              f"{report['machine']['system']}, Python {report['machine']['python']}, {report['date']}.", "",
              f"The evaluations took {sum(e['seconds'] for e in report['evaluations'].values()) / 60:.0f} minutes "
              "together (wall-clock time, as each is below, on a machine that other work shared).", "",
              "| evaluation | command | seconds |", "| --- | --- | --- |"]
    for name, entry in report["evaluations"].items():
        command = re.sub(r"/\S*?/out/evaluation", "out/evaluation", entry["command"])   # the run's own folder
        lines.append(f"| {name} | `{command}` | {entry['seconds']:.0f} |")
    lines += ["", "The figures of each, as the report holds them:", "", "```json",
              json.dumps({n: e.get("figures", e.get("error")) for n, e in report["evaluations"].items()}, indent=1),
              "```", ""]
    return "\n".join(lines)


def evaluation_names() -> list:
    """The evaluations `make evaluate` runs, by name (.ci/evaluate.py)."""
    sys.path.insert(0, str(Path(__file__).parent))
    from evaluate import evaluations
    return [*evaluations(Path("out")), "imported_scans_worlds_1_3"]


if __name__ == "__main__":
    report = json.loads(Path(sys.argv[1] if len(sys.argv) > 1 else REPORT).read_text())
    print(page(report, evaluation_names()), end="")
