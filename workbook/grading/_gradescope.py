"""Grading results in Gradescope's autograder format: one results.json per submission."""
from __future__ import annotations

import json
from pathlib import Path

from ..base import atomic_write_text


def gradescope_results(rows) -> dict:
    """Gradescope's results.json for one notebook's rows: score, max_score
    and one test per exercise (name, score, max_score, output, status)."""
    tests = []
    for r in rows:
        if not r["grade_id"]:
            continue
        output = "passed" if r["passed"] else r["hint"]
        if r["status"] != "graded" and r["status"] not in output:
            output = f"{output} ({r['status']})" if output else r["status"]
        tests.append({"name": f"{r['exercise']} ({r['grade_id']})", "score": r["score"], "max_score": r["points"],
                      "output": output, "status": "passed" if r["passed"] else "failed"})
    result = {"score": sum(t["score"] for t in tests), "max_score": sum(t["max_score"] for t in tests),
              "tests": tests}
    if not tests and rows:
        result["output"] = rows[0]["status"]
    return result


def write_gradescope(rows, out_dir) -> list:
    """Write OUT_DIR/STEM/results.json for each notebook of `rows`; returns the paths."""
    by = {}
    for r in rows:
        by.setdefault(r["notebook"], []).append(r)
    written = []
    for name, mine in by.items():
        path = Path(out_dir) / Path(name).stem / "results.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(path, json.dumps(gradescope_results(mine), indent=2) + "\n")
        written.append(path)
    return written
