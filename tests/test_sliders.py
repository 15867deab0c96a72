"""A curious learner moves every slider to its ends and types a value past
them: the function behind it must then show a result or one sentence, never
raise. This module holds the code that drives them inside a notebook's own
kernel, after Run All (so a slider whose resources a later cell closed fails
here too), and the check of what it reports; tests/test_notebook_claims.py
(quick mode) and tests/test_notebook_execution.py (full mode) run it in the
one execution each notebook gets.

`workbook.view.live` is wrapped, before the notebook's first cell, to record
each (function, shown widgets, controls) it is given; at the end, for every
control, the function is called with that control at its minimum, at its
maximum and (for a numeric slider) at one value past its maximum, the other
controls at their values, and then once more at the values the learner left."""
import json

import pytest

RECORD = '''
import workbook.view as __wb_view
__wb_live__ = []
def __wb_recording(live):
    def recorded(function, *shown, **controls):
        __wb_live__.append((function, shown, controls))
        return live(function, *shown, **controls)
    return recorded
__wb_view.live = __wb_recording(__wb_view.live)
'''

DRIVE = '''
def __wb_drive_sliders():
    import contextlib, hashlib, io
    def values(control):
        if hasattr(control, "options"):          # Dropdown, SelectionSlider: its first and last choice
            choices = [o[1] if isinstance(o, tuple) else o for o in control.options]
            return [("first", choices[0]), ("last", choices[-1])]
        if isinstance(control.value, bool):
            return [("off", False), ("on", True)]
        low, high = control.min, control.max
        past = high + 1 if isinstance(high, int) else high + (high - low)
        return [("min", low), ("max", high), ("past max", past)]
    def shown_state(shown):
        data = [w.value if isinstance(w.value, bytes) else str(w.value).encode() for w in shown]
        return hashlib.sha256(b"\\0".join(data)).hexdigest()
    reports = []
    for function, shown, controls in __wb_live__:
        left = {name: control.value for name, control in controls.items()}
        for name, control in controls.items():
            for end, value in values(control):
                printed = io.StringIO()
                try:
                    with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(printed):
                        function(**{**left, name: value})
                    error = ""
                except Exception as e:
                    error = f"{type(e).__name__}: {e}"
                reports.append({"function": function.__name__, "control": name, "end": end, "value": repr(value),
                                "error": error, "shown": shown_state(shown), "printed": printed.getvalue()})
        try:
            function(**left)
        except Exception:
            pass                                  # reported above, at the end that raised
    return reports
'''


def check_sliders(reports: list, notebook: str):
    """Every call returned, and each slider's two ends show different things."""
    errors = [f"{r['function']}({r['control']}={r['value']}) [{r['end']}]: {r['error']}" for r in reports if r["error"]]
    assert not errors, f"{notebook}: a slider's function raised:\n" + "\n".join(errors)
    by_control = {}
    for r in reports:
        by_control.setdefault((r["function"], r["control"]), {})[r["end"]] = r["shown"]
    same = [f"{f}({c})" for (f, c), ends in by_control.items() if "min" in ends and ends["min"] == ends["max"]]
    assert not same, f"{notebook}: the picture is the same at both ends of {same}"


def drive(live_calls) -> list:
    """Runs DRIVE here, on recorded (function, shown, controls): for the tests below."""
    namespace = {"__wb_live__": live_calls}
    exec(DRIVE, namespace)
    return json.loads(json.dumps(namespace["__wb_drive_sliders"]()))


def test_the_driver_reports_an_error_at_the_end_that_raises_and_what_each_end_shows():
    import ipywidgets as widgets
    label = widgets.Label()

    def show(index=0):
        label.value = f"item {[10, 20, 30][index]}"

    reports = drive([(show, (label,), {"index": widgets.IntSlider(value=1, min=0, max=2)})])
    assert [(r["end"], r["value"]) for r in reports] == [("min", "0"), ("max", "2"), ("past max", "3")]
    assert [bool(r["error"]) for r in reports] == [False, False, True] and "IndexError" in reports[2]["error"]
    assert reports[0]["shown"] != reports[1]["shown"]
    assert label.value == "item 20"     # left as the learner left it
    with pytest.raises(AssertionError, match=r"show\(index=3\)"):
        check_sliders(reports, "toy")


def test_the_driver_passes_a_function_that_answers_every_value_and_catches_a_dead_picture():
    import ipywidgets as widgets
    label, still = widgets.Label(), widgets.Label(value="the same")

    def show(fraction=0.5, colour="hsv", normals=True):
        label.value = f"{fraction} {colour} {normals}" if 0 <= fraction <= 1 else "a fraction is from 0 to 1"

    controls = {"fraction": widgets.FloatSlider(value=0.5, min=0.0, max=1.0),
                "colour": widgets.Dropdown(options=["hsv", "rgb"]), "normals": widgets.Checkbox(value=True)}
    reports = drive([(show, (label,), controls)])
    assert [r["end"] for r in reports] == ["min", "max", "past max", "first", "last", "off", "on"]
    assert reports[2]["value"] == "2.0"
    check_sliders(reports, "toy")
    with pytest.raises(AssertionError, match="the same at both ends"):
        check_sliders(drive([(lambda seed=0: None, (still,), {"seed": widgets.IntSlider(min=0, max=5)})]), "toy")
