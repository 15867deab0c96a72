"""In the grading process: the inputs a learner's function gets, drawn from a secret seed, and the judgement of its answers.

`calls_for(exercise, secret)` runs the exercise's grader on the package's own
answer with its test inputs drawn from `secret` and records the arguments of
each call: the learner's kernel gets those calls as plain data. `judge`
runs the same grader (same secret, same inputs) on a stand-in that returns
the learner's recorded answers in order, so every check and hint of the
graders applies, in this process, out of the learner's reach. A solution
cell that names the package's answer, its reference solutions or its source
(`reference_named`), or a kernel that reports the package's answer called,
scores zero with that reason.
"""
from __future__ import annotations

import ast
import copy
import io
from contextlib import redirect_stdout
from dataclasses import dataclass

import numpy as np

from .. import exercises      # its answers load on first use (perception, learning): not in the child

ATTEMPTS = 5


@dataclass(frozen=True)
class Verdict:
    """One exercise's judgement: passed or not, the one-sentence hint, the mistake's name."""

    passed: bool
    hint: str
    mistake: str = ""


class _LearnerRaised(Exception):
    def __init__(self, name: str, text: str):
        super().__init__(text)
        self.name, self.text = name, text


def _grader(exercise):
    return getattr(exercises, exercise.grader)        # the package's graders, in this process


def _derived(secret: int, attempt: int) -> int:
    return int(np.random.SeedSequence([int(secret), attempt]).generate_state(1, np.uint64)[0])


def calls_for(exercise, secret: int) -> tuple:
    """(the secret the inputs were drawn from, [args of each call]): the
    grader's calls with the package's answer, drawn from `secret` (or the
    next derived secret, if the package's answer does not pass on those)."""
    reference = exercises.REFERENCES[exercise.function][0]
    for attempt in range(ATTEMPTS):
        used, calls = _derived(secret, attempt), []

        def record(*args):
            calls.append(copy.deepcopy(args))
            return reference(*args)
        record.__name__ = exercise.function
        try:
            with exercises.drawn_from(used), redirect_stdout(io.StringIO()):
                _grader(exercise)(record)
            return used, calls
        except exercises.ExerciseFailed:
            continue
    raise RuntimeError(f"the package's answer to {exercise.function} fails its grader on {ATTEMPTS} secrets")


def reference_named(exercise, sources, others=()) -> str:
    """The name the exercise's solution cells (`sources`) use to reach the
    package's answer, or that any solution cell of the notebook (`others`
    too) uses to reach the reference solutions, the package's source or the
    grading machinery in the kernel ("" if none)."""
    own = set(exercises.REFERENCES[exercise.function][1]) | set(exercises.FORBIDDEN)
    for source, names in [(s, own) for s in sources] + [(s, set(exercises.FORBIDDEN)) for s in others]:
        try:
            tree = ast.parse(source)
        except SyntaxError:
            continue
        for node in ast.walk(tree):
            found = (node.id if isinstance(node, ast.Name) else node.attr if isinstance(node, ast.Attribute)
                     else node.arg if isinstance(node, ast.keyword) else None)
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                modules = [a.name for a in node.names] + [getattr(node, "module", None) or ""]
                found = next((m for m in modules for part in m.split(".") if part in names), None)
                found = found or next((a.name for a in node.names if a.name in names), None)
            if found in names or (isinstance(found, str) and found.split(".")[0] in names):
                return found
    return ""


SETUP_MODULES = ("sys", "gc", "importlib", "builtins", "ctypes", "inspect", "workbook.grading",
                 "workbook.exercises.solutions")


def setup_named(source: str) -> str:
    """What the setup cell's imports (the only part of it the kernel runs)
    bring in to reach the grading machinery or hide the package's answer:
    the modules above, workbook.exercises itself or anything of it but its
    grade_* functions and ExerciseFailed (which the grader cells catch to
    show their verdict in one line), or a package answer under another name
    ("" if none)."""
    answers = {n for _, names in exercises.REFERENCES.values() for n in names}
    try:
        tree = ast.parse(source)
    except SyntaxError:
        return ""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name in SETUP_MODULES or a.name.split(".")[0] in SETUP_MODULES or a.name.startswith(
                        ("workbook.exercises", "workbook.grading")):
                    return a.name
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ""
            for a in node.names:
                full = f"{module}.{a.name}"
                if module.split(".")[0] in SETUP_MODULES or module.startswith(SETUP_MODULES) or \
                        full.startswith(("workbook.exercises", "workbook.grading")) and not (
                        module == "workbook.exercises" and (a.name.startswith("grade_") or a.name == "ExerciseFailed")) or \
                        (a.name in answers and a.asname not in (None, a.name)):
                    return full if a.asname is None else f"{full} as {a.asname}"
    return ""


def _hint_raised(exercise, name: str, text: str) -> Verdict:
    if name == "NotImplementedError":
        return Verdict(False, "not done: the stub still raises NotImplementedError", "not_done")
    if name == "ReferenceUsed":
        return _reference_verdict(exercise, "called it")
    return Verdict(False, f"your function raised {name}: {text}", "raised")


def _reference_verdict(exercise, how: str) -> Verdict:
    return Verdict(False, f"this is the package's own answer, not yours ({how}): write {exercise.function} "
                          "yourself", "package_reference")


def judge(exercise, secret: int, answers, sources=(), others=(), setup: str = "") -> Verdict:
    """The verdict on `answers` (what the kernel wrote for the calls drawn
    from `secret`), with the exercise's solution cells' `sources`, the
    notebook's other solution cells `others` and the `setup` cell as run."""
    named = reference_named(exercise, sources, others)
    if named in exercises.REFERENCES[exercise.function][1]:
        return _reference_verdict(exercise, f"a solution cell uses {named}")
    if named:
        return Verdict(False, f"a solution cell uses {named}, which reaches the workbook's own code, its reference "
                              f"solutions, the grader or the kernel's insides: write {exercise.function} with NumPy "
                              "and SciPy", "package_reference")
    named = setup_named(setup)
    if named:
        return Verdict(False, f"the setup cell imports {named}, which the notebook does not need: put it back as "
                              "handed out", "package_reference")
    if not isinstance(answers, dict) or not isinstance(answers.get("results"), list):
        return Verdict(False, "no answers came back from the kernel", "no_answers")
    if answers.get("reference"):
        return _reference_verdict(exercise, "the kernel saw " + ", ".join(map(str, answers["reference"])))
    results = list(answers["results"])

    def replay(*args):
        if not results:
            raise exercises.ExerciseFailed("the kernel sent fewer answers than calls", "no_answers")
        r = results.pop(0)
        if not isinstance(r, dict):
            raise exercises.ExerciseFailed("the kernel's answer is not plain data", "not_plain_data")
        if "raised" in r:
            raise _LearnerRaised(*[str(x) for x in list(r["raised"])[:2]])
        if "ok" not in r:
            raise exercises.ExerciseFailed(f"return numbers, arrays, tuples, lists, dicts or strings, not a "
                                 f"{r.get('unsendable', 'thing of another type')}", "not_plain_data")
        return r["ok"]
    replay.__name__ = exercise.function
    try:
        with exercises.drawn_from(secret), redirect_stdout(io.StringIO()):
            _grader(exercise)(replay)
    except exercises.ExerciseFailed as exc:
        return Verdict(False, exc.hint, exc.mistake)
    except _LearnerRaised as exc:
        return _hint_raised(exercise, exc.name, exc.text)
    except Exception as exc:        # an answer the checks could not take: still the learner's
        return Verdict(False, f"your answer could not be checked: {type(exc).__name__}: {exc}", "unchecked")
    return Verdict(True, "")
