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


def _figures(report: dict, name: str) -> dict:
    entry = report["evaluations"][name]
    if "figures" not in entry:
        raise ValueError(f"the report's {name} failed: {entry.get('error')}")
    return entry["figures"]


def sentences(report: dict) -> list:
    """The README's sentences quoting the report, each a figure as measured."""
    rec = {f: _figures(report, f"recognition_{f}_50") for f in ("spread", "close")}
    pick = {f: _figures(report, f"pick_and_place_{f}_50") for f in ("spread", "close")}
    sp, cl = pick["spread"], pick["close"]
    s, c = sp["slice"], cl["slice"]
    out = [
        f"On the 50 scenes of clutter series 0, {rec['spread']['correct']} of the {rec['spread']['objects']} "
        f"objects at least half visible are labelled right in the spread family "
        f"({_pct(rec['spread']['accuracy'])}) and {rec['close']['correct']} of {rec['close']['objects']} in the "
        f"close family ({_pct(rec['close']['accuracy'])}).",
        f"Pick-and-place on the same scenes places {sp['placed']} of the {sp['pickable']} recognised objects "
        f"within reach in the spread family ({_pct(sp['rate'])}) and {cl['placed']} of {cl['pickable']} in the "
        f"close family ({_pct(cl['rate'])}); {sp['picks_knocking_a_neighbour_off']} and "
        f"{cl['picks_knocking_a_neighbour_off']} picks knocked a neighbour off the table, "
        f"{sp['picks_toppling_a_neighbour']} and {cl['picks_toppling_a_neighbour']} toppled one.",
        f"CI runs each family's first scenes and asserts these figures within one object: the spread family's "
        f"first {s['scenes']} place {s['placed']} of {s['pickable']}, with {s['knocked_off']} objects knocked off "
        f"the table, {s['picks_knocking_a_neighbour_off']} picks knocking a neighbour off and "
        f"{s['picks_toppling_a_neighbour']} toppling one; the close family's first {c['scenes']} place "
        f"{c['placed']} of {c['pickable']}, with {c['knocked_off']}, {c['picks_knocking_a_neighbour_off']} and "
        f"{c['picks_toppling_a_neighbour']}.",
        f"A run on another 50 scenes should land within {rec['spread']['holdout_tolerance_points']} percentage "
        f"points of the spread family's recognition rate and {rec['close']['holdout_tolerance_points']} of the "
        f"close family's, and within {sp['holdout_tolerance_points']} and {cl['holdout_tolerance_points']} of "
        f"their pick-and-place rates (three standard deviations of each rate over the scenes).",
    ]
    worlds = [_figures(report, f"worlds_1_3_seed_{seed}") for seed in (0, 1, 2)]
    challenge, scans = _figures(report, "challenge"), _figures(report, "imported_scans_worlds_1_3")
    placed = ", ".join("{placed} of {requested}".format(**w) for w in worlds)
    knocked = ", ".join(str(w["knocked_off"]) for w in worlds)
    out.append(f"Worlds 1 to 3 place {placed} of the requested objects with seeds 0, 1 and 2 ({knocked} "
               f"knocked off the table); the challenge world places {challenge['placed']} of "
               f"{challenge['requested']}; the imported scans, cross-validated at {scans['cv_accuracy']:.3f}, "
               f"place {scans['placed']} of {scans['requested']} in worlds 1 to 3.")
    machine = report["machine"]
    out.append(f"These figures are those of docs/evaluation/report.json (`make evaluate` at commit "
               f"{report['commit'][:7]}, on {machine['cores']} cores of an {machine['processor']}, "
               f"{report['date'][:10]}).")
    return out


def page(report: dict) -> str:
    """docs/evaluation.md: what `make evaluate` measured, the sentences the README quotes, and each
    evaluation's command, figures and time."""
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


if __name__ == "__main__":
    print(page(json.loads(Path(sys.argv[1] if len(sys.argv) > 1 else REPORT).read_text())), end="")
