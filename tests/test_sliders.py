"""A curious learner moves every slider to its ends and types a value past
them: the function behind it must then show a result or one sentence, never
raise. This module holds the code that drives them inside a notebook's own
kernel, after Run All (so a slider whose resources a later cell closed fails
here too), and the check of what it reports; tests/test_notebook_execution.py
runs it in the one execution each notebook gets (full mode in make test-full).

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
    import contextlib, hashlib, io, re
    def values(control):
        if hasattr(control, "options"):          # Dropdown, SelectionSlider: its first and last choice
            choices = [o[1] if isinstance(o, tuple) else o for o in control.options]
            return [("first", choices[0]), ("last", choices[-1])]
        if isinstance(control.value, bool):
            return [("off", False), ("on", True)]
        low, high = control.min, control.max
        past = high + 1 if isinstance(high, int) else high + (high - low)
        return [("min", low), ("max", high), ("past max", past)]
    def shown_state(shown):                      # what the learner sees; times in ms do not count
        data = [w.value if isinstance(w.value, bytes) else re.sub(r"[0-9.]+ ?ms", "", str(w.value)).encode()
                for w in shown]
        return hashlib.sha256(b"\\0".join(data)).hexdigest()
    def call(function, shown, setting):
        printed = io.StringIO()
        try:
            with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(printed):
                function(**setting)
            return "", shown_state(shown), printed.getvalue()
        except Exception as e:
            return f"{type(e).__name__}: {e}", shown_state(shown), printed.getvalue()
    calls, inert = [], []
    for function, shown, controls in __wb_live__:
        left = {name: control.value for name, control in controls.items()}
        for name, control in controls.items():
            ends = {}
            for end, value in values(control):
                error, state, printed = call(function, shown, {**left, name: value})
                ends[end] = state
                calls.append({"function": function.__name__, "control": name, "end": end, "value": repr(value),
                              "error": error, "printed": printed})
            if "min" in ends and ends["min"] == ends["max"]:
                # a control may matter only under another's choice (DBSCAN's min_points): try those
                others = [(o, v) for o, c in controls.items() if o != name and (hasattr(c, "options")
                          or isinstance(c.value, bool)) for _, v in values(c)]
                if not any(call(function, shown, {**left, o: v, name: control.min})[1]
                           != call(function, shown, {**left, o: v, name: control.max})[1] for o, v in others):
                    inert.append(f"{function.__name__}({name})")
        call(function, shown, left)
    return {"calls": calls, "inert": inert}
'''


def check_sliders(report: dict, notebook: str):
    """Every call returned, and each slider's two ends show different
    things (under the other controls' values, or under one other choice)."""
    errors = [f"{r['function']}({r['control']}={r['value']}) [{r['end']}]: {r['error']}"
              for r in report["calls"] if r["error"]]
    assert not errors, f"{notebook}: a slider's function raised:\n" + "\n".join(errors)
    assert not report["inert"], f"{notebook}: the picture is the same at both ends of {report['inert']}"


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

    report = drive([(show, (label,), {"index": widgets.IntSlider(value=1, min=0, max=2)})])
    calls = report["calls"]
    assert [(r["end"], r["value"]) for r in calls] == [("min", "0"), ("max", "2"), ("past max", "3")]
    assert [bool(r["error"]) for r in calls] == [False, False, True] and "IndexError" in calls[2]["error"]
    assert report["inert"] == []
    assert label.value == "item 20"     # left as the learner left it
    with pytest.raises(AssertionError, match=r"show\(index=3\)"):
        check_sliders(report, "toy")


def test_the_driver_passes_a_function_that_answers_every_value_and_catches_a_dead_picture():
    import ipywidgets as widgets
    label, still = widgets.Label(), widgets.Label(value="the same")

    def show(fraction=0.5, colour="hsv", normals=True):
        label.value = f"{fraction} {colour} {normals}" if 0 <= fraction <= 1 else "a fraction is from 0 to 1"

    controls = {"fraction": widgets.FloatSlider(value=0.5, min=0.0, max=1.0),
                "colour": widgets.Dropdown(options=["hsv", "rgb"]), "normals": widgets.Checkbox(value=True)}
    report = drive([(show, (label,), controls)])
    assert [r["end"] for r in report["calls"]] == ["min", "max", "past max", "first", "last", "off", "on"]
    assert report["calls"][2]["value"] == "2.0"
    check_sliders(report, "toy")
    with pytest.raises(AssertionError, match="the same at both ends"):
        check_sliders(drive([(lambda seed=0: None, (still,), {"seed": widgets.IntSlider(min=0, max=5)})]), "toy")


def test_a_slider_that_matters_under_another_choice_only_is_not_inert_and_timings_do_not_count():
    import ipywidgets as widgets
    label = widgets.Label()

    def show(method="euclidean", min_points=1):
        label.value = f"{method}" + (f", min_points {min_points}" if method == "dbscan" else "") + f": {min_points * 1.5} ms"

    controls = {"method": widgets.Dropdown(options=["euclidean", "dbscan"]),
                "min_points": widgets.IntSlider(value=1, min=1, max=30)}
    assert drive([(show, (label,), controls)])["inert"] == []
    controls = {"method": widgets.Dropdown(options=["euclidean", "grid"]),
                "min_points": widgets.IntSlider(value=1, min=1, max=30)}
    assert drive([(show, (label,), controls)])["inert"] == ["show(min_points)"]
