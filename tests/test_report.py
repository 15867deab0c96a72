"""The main job's report as types: a real run's RunReport reads back from its JSON as itself, the file the
command line writes is the reports' to_json(), and its keys and types are the ones docs/command-line.md lists."""
import json
import re
from dataclasses import replace
from pathlib import Path

import pytest

import workbook.cli._run as run_command
from workbook.base import WorkbookError
from workbook.cli import main
from workbook.jobs import PickRecord, RunReport, RunTotals, failure_from_text
from workbook.manipulation import Failure, FailureKind

DOCS = Path(__file__).resolve().parent.parent / "docs" / "command-line.md"

# A detail for each kind as the job writes it (see workbook.manipulation's picker and workbook.jobs' judge).
DETAILS = {
    FailureKind.NOT_PERCEIVED: "no table plane found in the cloud",
    FailureKind.NO_CLUSTERS: "", FailureKind.MOVED: "", FailureKind.TOO_WIDE: "",
    FailureKind.NO_GRASP: "top: approach in collision; side: unreachable",
    FailureKind.NO_PATH_TO_OBJECT: "", FailureKind.CLOSED_ON_NOTHING: "", FailureKind.SLIPPED: "",
    FailureKind.NO_PATH_TO_BOX: "", FailureKind.DROPPED: "", FailureKind.NOT_IN_BOX: "",
    FailureKind.COUNTED_ELSEWHERE: "soap#2",
    FailureKind.KNOCKED_NEIGHBOUR: "glue, soap2",
    FailureKind.TOPPLED_NEIGHBOUR: "soap",
}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """World 1 run through the command line in this process: (the RunReports that `run_world` returned,
    the JSON of out/run_report.json)."""
    out, made = tmp_path_factory.mktemp("run"), []
    real = run_command.run_world
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(run_command, "run_world", lambda *a, **k: made.append(real(*a, **k)) or made[-1])
        assert main(["run", "--world", "1", "--out", str(out)]) == 0
    return made, json.loads((out / "run_report.json").read_text())


def test_every_kind_of_failure_reads_back_from_its_text():
    assert set(DETAILS) == set(FailureKind)          # a new kind needs a detail here, and its text must parse
    for kind, detail in DETAILS.items():
        failure = Failure(kind, detail)
        assert failure_from_text(str(failure)) == failure, kind
    assert failure_from_text(None) is None
    assert failure_from_text("top: unreachable") == Failure(FailureKind.NO_GRASP, "top: unreachable")


def test_the_report_file_is_the_runs_reports_as_json(run):
    reports, written = run
    assert len(reports) == 1 and isinstance(reports[0], RunReport)
    assert written["worlds"] == [reports[0].to_json()]
    total = RunTotals.of(reports, written["total"]["seconds"])
    assert written["total"] == total.to_json() and written["assist"] is False
    assert total.placed_correctly == total.requested == 3 == len(reports[0].rows)


def test_a_report_reads_back_from_its_json_text_as_itself(run):
    (report,), written = run
    assert report.snapshot is not None and report.requests_file is not None
    assert RunReport.from_json(json.loads(json.dumps(report.to_json()))) == report
    # and with what a run that went wrong holds: failures, a history, a disturbed neighbour, a row not placed
    first = replace(report.rows[0], placed=False, failure=Failure(FailureKind.KNOCKED_NEIGHBOUR, "soap2"),
                    history=(Failure(FailureKind.SLIPPED), Failure(FailureKind.NO_GRASP, "side: unreachable")),
                    disturbed=(Failure(FailureKind.KNOCKED_NEIGHBOUR, "soap2"),), deferred=True)
    worse = replace(report, rows=(first, *report.rows[1:]), knocked_off=("soap2",), snapshot=None)
    back = RunReport.from_json(json.loads(json.dumps(worse.to_json())))
    assert back == worse and back.placed_correctly == 2 and back.rows[0].failure.kind is FailureKind.KNOCKED_NEIGHBOUR
    assert "snapshot" not in worse.to_json()
    assert RunTotals.from_json(written["total"]).to_json() == written["total"]
    assert all(PickRecord.from_json(r.to_json()) == r for r in report.rows)


def test_a_report_whose_counts_or_keys_are_wrong_is_refused(run):
    (report,), _ = run
    good = report.to_json()
    for bad, field in (({**good, "placed_correctly": 2}, "placed_correctly"),
                       ({k: v for k, v in good.items() if k != "order"}, "order"),
                       ({**good, "colour": "red"}, "colour"),
                       ({**good, "rows": [{**good["rows"][0], "grip": 1}] + good["rows"][1:]}, "grip")):
        with pytest.raises(WorkbookError, match=re.escape(field)):
            RunReport.from_json(bad)


# -- the documented keys and types ------------------------------------------------------------------

def documented_tables() -> dict:
    """docs/command-line.md's tables of the run's report: caption (`**A row**` -> "row") -> {key: type}."""
    text = DOCS.read_text(encoding="utf-8").split("### The run's report", 1)[1].split("\n## ", 1)[0]
    tables = {}
    for caption, body in re.findall(r"^\*\*(?:The|A) (\w+)\*\*\n\n((?:\|.*\n)+)", text, re.M):
        rows = [[c.strip() for c in line.strip("|").split("|")] for line in body.splitlines()[2:]]
        tables[caption] = {key.strip("`"): kind for key, kind, _ in rows}
    return tables


SIMPLE = {"string": lambda v: isinstance(v, str), "boolean": lambda v: isinstance(v, bool),
          "integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
          "number": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)}


def mismatches(value, kind: str, tables: dict, where: str) -> list:
    """Where `value` (parsed JSON) is not of the documented `kind`: a simple type, "X or null", "list of X"
    or a table's caption (exactly that table's keys, each of its type)."""
    if kind.endswith(" or null"):
        return [] if value is None else mismatches(value, kind[:-len(" or null")], tables, where)
    if kind.startswith("list of "):
        if not isinstance(value, list):
            return [f"{where}: not a list"]
        return [m for i, v in enumerate(value) for m in mismatches(v, kind[len("list of "):], tables, f"{where}[{i}]")]
    if kind in tables:
        if not isinstance(value, dict) or list(value) != list(tables[kind]):
            return [f"{where}: keys {list(value) if isinstance(value, dict) else value!r}, documented "
                    f"{list(tables[kind])}"]
        return [m for key, k in tables[kind].items() for m in mismatches(value[key], k, tables, f"{where}.{key}")]
    return [] if SIMPLE[kind](value) else [f"{where}: {value!r} is not a {kind}"]


def test_the_checker_of_documented_types_finds_a_wrong_type_and_a_missing_key():
    tables = {"thing": {"name": "string", "sizes": "list of number", "note": "string or null"}}
    assert mismatches({"name": "a", "sizes": [1, 2.5], "note": None}, "thing", tables, "x") == []
    assert mismatches({"name": "a", "sizes": [1, True], "note": 3}, "thing", tables, "x") == [
        "x.sizes[1]: True is not a number", "x.note: 3 is not a string"]
    assert mismatches({"name": "a", "note": None}, "thing", tables, "x") == [
        "x: keys ['name', 'note'], documented ['name', 'sizes', 'note']"]


def test_the_report_file_has_the_keys_and_types_the_command_line_page_documents(run):
    _, written = run
    tables = documented_tables()
    assert set(tables) == {"file", "world", "row", "cluster", "totals"}
    assert mismatches(written, "file", tables, "run_report.json") == []
    # a row with every failure field filled in, as a run that went wrong writes it
    (report,), _ = run
    row = replace(report.rows[0], failure=Failure(FailureKind.DROPPED), history=(Failure(FailureKind.SLIPPED),),
                  disturbed=(Failure(FailureKind.TOPPLED_NEIGHBOUR, "soap"),))
    assert mismatches(row.to_json(), "row", tables, "row") == []
