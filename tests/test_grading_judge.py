"""The judgement outside the learner's kernel: inputs drawn from a secret
seed, answers as plain data (JSON + npz, never pickle), the graders replayed
in the grading process."""
import io
import json
import os
from contextlib import redirect_stdout

import numpy as np
import pytest

from workbook.exercises import EXERCISES
from workbook.exercises._core import drawn_from
from workbook.exercises._references import REFERENCES
from workbook.exercises.solutions import load as load_solution, solution_source
from workbook.grading import ExchangeError, calls_for, judge
from workbook.grading._exchange import load, save
from workbook.world import load_world


def _answers(fn, calls):
    results = []
    for args in calls:
        try:
            results.append({"ok": fn(*args)})
        except Exception as exc:
            results.append({"raised": [type(exc).__name__, str(exc)]})
    return {"results": results, "reference": []}


def _through_files(tmp_path, value, classes=False):
    save(tmp_path / "x", value)
    return load(tmp_path / "x", classes=classes)


def test_plain_data_keeps_its_types(tmp_path):
    value = {"a": (1, 2.5, "s", None, True), 3: [np.arange(4), np.float64(1.5), np.int32(7)],
             "nested": {"m": np.zeros((2, 3), bool)}}
    back = _through_files(tmp_path, value)
    assert back.keys() == value.keys() and back["a"] == value["a"] and isinstance(back["a"], tuple)
    assert isinstance(back[3], list) and np.array_equal(back[3][0], np.arange(4))
    assert type(back[3][1]) is np.float64 and type(back[3][2]) is np.int32
    assert back["nested"]["m"].dtype == bool and back["nested"]["m"].shape == (2, 3)


def test_a_dataclass_is_read_back_only_in_the_kernel(tmp_path):
    box = load_world(2).boxes[0]
    assert _through_files(tmp_path, (box,), classes=True) == (box,)
    with pytest.raises(ExchangeError):
        _through_files(tmp_path, (box,))


def test_objects_pickles_and_damaged_files_are_refused(tmp_path):
    for bad in (object(), np.array([object()]), np.array(["text"]), {1, 2}):
        with pytest.raises(ExchangeError):
            save(tmp_path / "bad", bad)
    save(tmp_path / "x", [np.arange(3)])
    np.save(tmp_path / "obj.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    os.replace(tmp_path / "obj.npy", tmp_path / "x.npz")            # a pickle where the arrays should be
    with pytest.raises(ExchangeError):
        load(tmp_path / "x")
    (tmp_path / "y.json").write_text(json.dumps({"c": "os:system", "f": {}}))
    np.savez(tmp_path / "y.npz")
    with pytest.raises(ExchangeError):
        load(tmp_path / "y", classes=True)                          # only the workbook's classes, even there
    (tmp_path / "z.json").write_text("[" * 100000 + "]" * 100000)
    np.savez(tmp_path / "z.npz")
    with pytest.raises(ExchangeError):
        load(tmp_path / "z")
    os.symlink(tmp_path / "x.npz", tmp_path / "w.npz")
    (tmp_path / "w.json").write_text("[]")
    with pytest.raises(ExchangeError):
        load(tmp_path / "w")


def _visible_calls(e):
    calls = []
    reference = REFERENCES[e.function][0]

    def record(*args):
        calls.append(args)
        return reference(*args)
    with drawn_from(None), redirect_stdout(io.StringIO()):
        getattr(__import__("workbook.exercises", fromlist=["x"]), e.grader)(record)
    return calls


@pytest.mark.parametrize("e", EXERCISES, ids=lambda e: e.function)
def test_the_reference_solution_passes_on_secret_inputs_and_hard_coded_answers_fail(e, tmp_path):
    secret, calls = calls_for(e, 2026)
    visible = _visible_calls(e)
    assert len(calls) == len(visible)
    assert any(not all(_same(a, b) for a, b in zip(c, v)) for c, v in zip(calls, visible))
    solution = load_solution(e.function)
    answers = _through_files(tmp_path, _answers(solution, _through_files(tmp_path, calls, classes=True)))
    assert judge(e, secret, answers).passed
    # The outputs for the visible examples, replayed as a learner who hard-coded them would return them.
    hard_coded = _through_files(tmp_path, _answers(solution, visible))
    verdict = judge(e, secret, hard_coded)
    assert not verdict.passed and verdict.hint
    assert not judge(e, secret, {"results": [{"raised": ["NotImplementedError", "x"]}], "reference": []}).passed


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.shape(a) == np.shape(b) and np.array_equal(a, b, equal_nan=np.asarray(a).dtype.kind == "f")
    return a == b


def test_calls_drawn_from_a_secret_depend_on_it_and_only_on_it():
    e = next(e for e in EXERCISES if e.function == "my_depth_to_points")
    a, b, c = calls_for(e, 1), calls_for(e, 1), calls_for(e, 2)
    assert a[0] == b[0] and all(np.array_equal(x[0], y[0], equal_nan=True) for x, y in zip(a[1], b[1]))
    assert a[0] != c[0] and not np.array_equal(a[1][0][0], c[1][0][0], equal_nan=True)


def test_answers_that_are_the_packages_own_score_zero_with_that_reason():
    e = next(e for e in EXERCISES if e.function == "my_fit_plane")
    secret, calls = calls_for(e, 5)
    right = _answers(REFERENCES[e.function][0], calls)
    assert judge(e, secret, right).passed
    for source in ("from workbook.perception import fit_plane_ransac\n"
                   "def my_fit_plane(p, d, i, s):\n    return fit_plane_ransac(p, d, i, s)",
                   "import workbook.perception\nmy_fit_plane = workbook.perception.fit_plane_ransac",
                   "from workbook.exercises.solutions import my_fit_plane",
                   "src = open(__file__).read()",
                   "m = __import__('work' + 'book')"):
        verdict = judge(e, secret, right, [source])
        assert not verdict.passed and verdict.mistake == "package_reference", source
    verdict = judge(e, secret, right, ["def my_fit_plane(*a):\n    pass"], ["_wb_answer.answer = print"])
    assert verdict.mistake == "package_reference"
    verdict = judge(e, secret, dict(right, reference=["fit_plane_ransac"]), [solution_source(e.function)])
    assert not verdict.passed and "fit_plane_ransac" in verdict.hint


@pytest.mark.parametrize("e", EXERCISES, ids=lambda e: e.function)
def test_the_reference_solutions_source_is_not_taken_for_the_packages(e):
    """An honest answer (the reference solution's text typed in a cell) names
    nothing the static check refuses."""
    from workbook.grading._judge import reference_named
    assert reference_named(e, [solution_source(e.function)]) == ""


def test_gradescope_results_have_the_autograder_fields(tmp_path):
    from workbook.grading import write_gradescope
    row = {"notebook": "ann_03_ransac.ipynb", "exercise": "my_fit_plane", "grade_id": "ex03_fit_plane", "points": 3,
           "passed": False, "score": 0, "hint": "keep the sample with the MOST inliers", "seconds": 1.0,
           "status": "cpu limit"}
    broken = {"notebook": "bob.ipynb", "exercise": "", "grade_id": "", "points": 0, "passed": False, "score": 0,
              "hint": "unreadable notebook: x", "seconds": 0.0, "status": "unreadable notebook: x"}
    paths = write_gradescope([row, dict(row, exercise="my_x", grade_id="ex_x", passed=True, score=2, points=2,
                                        hint="", status="graded"), broken], tmp_path)
    assert sorted(p.relative_to(tmp_path).as_posix() for p in paths) == ["ann_03_ransac/results.json",
                                                                         "bob/results.json"]
    ann = json.loads((tmp_path / "ann_03_ransac" / "results.json").read_text())
    assert ann["score"] == 2 and ann["max_score"] == 5
    first, second = ann["tests"]
    assert first == {"name": "my_fit_plane (ex03_fit_plane)", "score": 0, "max_score": 3, "status": "failed",
                     "output": "keep the sample with the MOST inliers (cpu limit)"}
    assert second["status"] == "passed" and second["score"] == second["max_score"] == 2
    bob = json.loads((tmp_path / "bob" / "results.json").read_text())
    assert bob == {"score": 0, "max_score": 0, "tests": [], "output": "unreadable notebook: x"}
