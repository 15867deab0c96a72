"""Every notebook runs start to finish unattended, as nbconvert --execute,
papermill and VS Code's runner run it: nbclient executes it cell by cell with
a per-cell timeout. A cell that leaves the client waiting fails here instead
of costing the learner the whole timeout (notebook 01's lighting slider did:
1.4 s of work, 600 s of waiting, jupyter/nbclient#312). Errors fail the test,
except in the cells tagged raises-exception (the graders of exercise stubs),
and the cells marked `# NBVAL_CHECK_OUTPUT` must print what is committed.

`make test-full` runs this file with WORKBOOK_QUICK unset: every notebook
in full mode, as a learner's Run All does, with the claims and sliders of
tests/test_notebook_claims.py checked in the same run. `make test` leaves it
out (its browser test, tests/test_lab.py, runs the notebooks in quick mode);
with WORKBOOK_QUICK=1 it runs them with small sizes. In full mode each notebook that passes is saved,
outputs and all, in out/executed/, which `make docs` renders.

Why a cell could hang: nbclient imitates an ipywidgets Output widget by
sending each output it captures back to the kernel on the shell channel,
the channel on which it is waiting for the cell's reply; when the reply has
already arrived, the send swallows the socket's wake-up, and the client
sleeps until its timeout, then takes the reply without an error. So the test
checks the cause, which does not depend on timing: nothing but execute
requests goes to the kernel on the shell channel. The notebooks' sliders use
`workbook.view.live`, which needs no Output widget."""
from pathlib import Path

import pytest

from workbook import quick

NOTEBOOKS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("*.ipynb"))
EXECUTED = Path(__file__).resolve().parent.parent / "out" / "executed"   # full-mode runs, for make docs
CHECK = "# NBVAL_CHECK_OUTPUT"


def cell_timeout() -> int:
    """Seconds any one cell may take before nbclient stops waiting. It bounds
    a hang; it is not what detects one (see above), so it is generous: a
    learner's laptop or a shared runner may be several times slower than the
    2-core machine, where the slowest cell (notebook 09's challenge job, in
    quick mode too) takes under a minute idle and took over 2 minutes at a
    load of 15."""
    return 600 if quick() else 900


def printed(cell) -> str:
    return "".join(o["text"] for o in cell["outputs"] if o["output_type"] == "stream" and o["name"] == "stdout")


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_the_notebook_runs_unattended_start_to_finish(path):
    run_unattended(path)


def run_unattended(path: Path):
    """Executes the notebook once under nbclient and checks that it ran
    through, sent only execute requests, printed its checked outputs, that
    its claims hold and its sliders answer at their ends
    (tests/test_notebook_claims.py). Returns the executed notebook."""
    import nbformat
    from nbclient import NotebookClient
    from test_notebook_claims import collect, instrument
    nb = nbformat.read(path, as_version=4)
    expected = [(c, printed(c)) for c in nb.cells if c.cell_type == "code" and CHECK in c.source]
    claims = instrument(nb, path.stem, quick())
    client = NotebookClient(nb, timeout=cell_timeout(), allow_errors=False,
                            resources={"metadata": {"path": str(path.parent)}})
    sent = []

    def watch_the_shell_channel(**_):
        send = client.kc.shell_channel.send

        def recorded(msg):
            sent.append(msg["header"]["msg_type"])
            return send(msg)
        client.kc.shell_channel.send = recorded

    client.on_notebook_start = watch_the_shell_channel
    if not quick():
        (EXECUTED / path.name).unlink(missing_ok=True)   # a failed run leaves no stale copy behind
    client.execute()   # raises CellExecutionError on an error, CellTimeoutError if the kernel is stuck
    assert sent and set(sent) <= {"execute_request", "kernel_info_request"}, \
        f"{path.name}: the client sent {sorted(set(sent) - {'execute_request', 'kernel_info_request'})} " \
        "to the kernel on the shell channel (an Output widget?), which can leave it waiting for its timeout"
    for cell, text in expected:
        assert printed(cell) == text, f"{path.name}: a checked cell printed something else:\n{cell.source[:200]}"
    collect(nb, claims, path.stem)     # checks the claims and takes the inserted cells out again
    if not quick():
        EXECUTED.mkdir(parents=True, exist_ok=True)
        partial = EXECUTED / f".{path.name}.partial"
        nbformat.write(nb, partial)
        partial.replace(EXECUTED / path.name)
    return nb


def test_live_calls_the_function_now_and_on_every_change_without_an_output_widget():
    import ipywidgets as widgets
    from workbook.view import figure_png, live
    import matplotlib.pyplot as plt
    image = widgets.Image(format="png")
    calls = []

    def draw(seed=1, size=2.0):
        calls.append((seed, size))
        fig, ax = plt.subplots(figsize=(size, size))
        ax.set_title(str(seed))
        image.value = figure_png(fig)

    slider, box = widgets.IntSlider(value=3, min=0, max=9), widgets.FloatSlider(value=2.0, min=1.0, max=4.0)
    panel = live(draw, image, seed=slider, size=box)
    assert calls == [(3, 2.0)] and image.value[:8] == b"\x89PNG\r\n\x1a\n"
    first = image.value
    slider.value = 5
    box.value = 3.0
    assert calls == [(3, 2.0), (5, 2.0), (5, 3.0)] and image.value != first
    assert list(panel.children) == [slider, box, image]
    assert not any(isinstance(w, widgets.Output) for w in panel.children)
    assert plt.get_fignums() == []   # figure_png closed every figure it drew
