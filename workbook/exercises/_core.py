"""What every grader shares: the failure it raises, and the refusal of the
package's own function passed as the answer."""
from __future__ import annotations

import contextlib
import contextvars

import numpy as np

_SECRET: contextvars.ContextVar = contextvars.ContextVar("grading_secret", default=None)


@contextlib.contextmanager
def drawn_from(secret):
    """Within this block the graders draw their test inputs from `secret`
    (an int the learner does not see) instead of their fixed, visible seeds;
    None keeps the visible ones."""
    token = _SECRET.set(None if secret is None else int(secret))
    try:
        yield
    finally:
        _SECRET.reset(token)


def case_seed(visible: int) -> int:
    """The seed a grader's case generator uses: `visible` in a notebook's
    own grader cell, one derived from it and the grading secret under
    `drawn_from`."""
    secret = _SECRET.get()
    if secret is None:
        return visible
    return int(np.random.SeedSequence([secret, visible]).generate_state(1, np.uint64)[0])


class ExerciseFailed(AssertionError):
    """The learner's answer is not right yet. The message (`hint`) says why in
    one sentence; `mistake` names the mistake recognised (a short identifier,
    "other" when the grader could not tell), for tests and for grading a class."""

    def __init__(self, hint: str, mistake: str = "other"):
        super().__init__(hint)
        self.hint = hint
        self.mistake = mistake


def _code_of(fn):
    return getattr(getattr(fn, "__func__", fn), "__code__", None)


def refuse_reference(fn, *references) -> None:
    """Raise ExerciseFailed if `fn` is one of `references` (the package's own
    functions, or the reference solutions of workbook.exercises.solutions),
    directly, wrapped by functools.wraps, or sharing its code object."""
    if not callable(fn):
        raise ExerciseFailed(f"pass your function itself (got a {type(fn).__name__})", "not_a_function")
    candidates = [fn, getattr(fn, "__wrapped__", None)]
    for ref in references:
        ref_code = _code_of(ref)
        for c in candidates:
            if c is None:
                continue
            if c is ref or (ref_code is not None and _code_of(c) is ref_code):
                name = getattr(ref, "__name__", "that function")
                raise ExerciseFailed(f"this is the package's own {name}, not your answer: write the function "
                                     "yourself (the grader compares yours with it)", "package_reference")


def solutions_for(key: str) -> tuple:
    """The reference solution objects for exercise `key`, or () when the
    solutions module is not there (a copy handed out without it)."""
    try:
        from .solutions import reference_functions  # optional: a copy handed out to learners has no solutions
    except ImportError:
        return ()
    return reference_functions(key)


def solution_source(function: str) -> str:
    """The reference solution's source for the learner's `function`;
    ExerciseFailed where this copy has no solutions (a learner's copy)."""
    try:
        from .solutions import solution_source as source  # optional: a copy handed out to learners has no solutions
    except ImportError:
        raise ExerciseFailed("this copy of the workbook has no reference solutions "
                             "(workbook/exercises/solutions.py): solve with the instructor's copy", "no_solutions") \
            from None
    return source(function)


def fn_name(fn) -> str:
    return getattr(fn, "__name__", "your function")


def passed(fn, what: str) -> bool:
    print(f"{fn_name(fn)}: all checks passed ({what})")
    return True


def as_array(got, what: str, dtype=float) -> np.ndarray:
    """`got` as an array, or ExerciseFailed naming what was expected."""
    if got is None:
        raise ExerciseFailed(f"your function returned None: return {what}", "returned_none")
    try:
        return np.asarray(got, dtype=dtype)
    except (TypeError, ValueError):
        raise ExerciseFailed(f"expected {what}, got a {type(got).__name__} that is not an array of numbers",
                             "not_an_array") from None
