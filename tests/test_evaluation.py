"""The figures the README and the docs quote are the committed evaluation's.

`make evaluate` (.ci/evaluate.py) measures them and writes one report; the
committed one is docs/evaluation/report.json. The README states them in
sentences made from that report (.ci/evaluation_page.py), docs/evaluation.md
is the page made from it, and the command line page's tables quote it too:
each is checked here against the report, so that a figure cannot drift from
its measurement (a new measurement changes the report, and these tests say
which sentence must change with it)."""
import importlib.util
import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
REPORT = ROOT / "docs" / "evaluation" / "report.json"


def _ci_module(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / ".ci" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def report() -> dict:
    return json.loads(REPORT.read_text())


def normalised(text: str) -> str:
    """Text with every run of white space one space (the README wraps its sentences anywhere)."""
    return " ".join(text.split())


def unquoted(sentences, text: str) -> list:
    """The sentences that `text` does not state word for word."""
    text = normalised(text)
    return [s for s in sentences if normalised(s) not in text]


def test_the_committed_report_measured_every_evaluation_at_a_commit_of_this_history(report):
    names = _ci_module("evaluation_page").evaluation_names()
    assert set(report["evaluations"]) == set(names), f"not measured: {set(names) - set(report['evaluations'])}"
    failed = {n: e["error"] for n, e in report["evaluations"].items() if "figures" not in e}
    assert not failed, failed
    assert report["machine"]["cores"] >= 1 and report["machine"]["processor"]
    commits = {report["commit"]} | {e["commit"] for e in report["evaluations"].values() if "commit" in e}
    for entry in [report, *report["evaluations"].values()]:   # an evaluation added by --resume names its own
        assert entry.get("clean", True) and entry.get("date", report["date"]).endswith("+00:00"), entry
    assert all(re.fullmatch(r"[0-9a-f]{40}", c) for c in commits), commits
    if shutil.which("git") and (ROOT / ".git").exists():
        for commit in commits:
            ancestor = subprocess.run(["git", "merge-base", "--is-ancestor", commit, "HEAD"], cwd=ROOT)
            assert ancestor.returncode == 0, f"the report's commit {commit} is not in this branch's history"


def test_the_readme_states_every_figure_of_the_committed_report(report):
    sentences = _ci_module("evaluation_page").sentences(report)
    missing = unquoted(sentences, (ROOT / "README.md").read_text())
    assert not missing, "README.md must state, word for word:\n" + "\n".join(missing)


def test_the_check_finds_a_figure_that_differs_by_one():
    sentences = ["places 236 of the 241 recognised objects (97.9%)."]
    assert unquoted(sentences, "It\nplaces 236 of the\n241 recognised objects (97.9%). More.") == []
    assert unquoted(sentences, "It places 235 of the 241 recognised objects (97.9%).") == sentences


def test_the_evaluation_page_is_made_from_the_committed_report(report):
    module = _ci_module("evaluation_page")
    page = module.page(report, module.evaluation_names())
    assert (ROOT / "docs" / "evaluation.md").read_text() == page, \
        "docs/evaluation.md is not the committed report's: python .ci/evaluation_page.py > docs/evaluation.md"


def _rows(text: str, pattern: str) -> tuple:
    found = re.findall(pattern, text)
    assert len(found) == 1, f"expected one row matching {pattern!r}, found {len(found)}"
    return found[0]


def test_the_command_line_pages_tables_quote_the_committed_report(report):
    text = (ROOT / "docs" / "command-line.md").read_text()
    for family, label in (("spread", r"`--family spread` \(default\)"), ("close", r"`--family close`")):
        f = report["evaluations"][f"recognition_{family}_50"]["figures"]
        correct, objects, pct, within, of = _rows(
            text, rf"\| {label} \| [^|]+ \| (\d+) of (\d+) \(([\d.]+)%\) \| (\d+) of (\d+)")
        assert (int(correct), int(objects), float(pct), int(within), int(of)) == \
            (f["correct"], f["objects"], round(100 * f["accuracy"], 1), f["pick_within_2cm"], f["pick_objects"])
        p = report["evaluations"][f"pick_and_place_{family}_50"]["figures"]
        row = _rows(text, rf"\| {family}, all 50 \| (\d+) \| (\d+) \| (\d+) \| (\d+) \(([\d.]+)%\)")
        assert tuple(map(float, row)) == (p["objects"], p["recognised"], p["pickable"], p["placed"],
                                          round(100 * p["rate"], 1))
        s = p["slice"]
        row = _rows(text, rf"\| {family}, first {s['scenes']} \| (\d+) \| (\d+) \| (\d+) \| (\d+)")
        assert tuple(map(int, row)) == (s["objects"], s["recognised"], s["pickable"], s["placed"])
