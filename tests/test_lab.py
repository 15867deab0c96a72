"""The notebooks as a learner meets them: JupyterLab in headless Chromium.

A JupyterLab server is started on a copy of every notebook in notebooks/
(a glob: a new notebook is included when it lands), in quick mode. One
Chromium opens each in turn, runs it with Run All, and then moves every
slider to an end of its range with the keyboard, as a learner would, after
the whole notebook has run. Checked: no dialog opens, no cell fails (other
than the graders of unsolved exercises, tagged `raises-exception`), every
widget renders, and each slider's move changes what its cell shows (the
status line or the picture beside it: a slider whose callback fails after
Run All moves its readout only). Notebooks 02 and 04 are checked further:
their status lines follow a value typed into a readout, and the meshcat
view is framed on the cloud. Each notebook's kernel is shut down before the
next one opens. Only the processes the test started (the server, in its own
session, and its kernels) are stopped.
"""
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from conftest import headless_chromium

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"
TOKEN = "workbook-browser-test"
NOTEBOOK_NAMES = sorted(p.name for p in NOTEBOOKS.glob("*.ipynb"))
RUN_ALL_SECONDS = 600   # the bound on one notebook's Run All, quick mode

# Every code cell's output in the notebook, as JupyterLab's model holds it.
OUTPUTS_JS = """
const nb = window.jupyterapp.shell.currentWidget;
const cells = nb.content.model.cells;
const rows = [];
for (let i = 0; i < cells.length; i++) {
  const c = cells.get(i);
  if (c.type !== 'code') continue;
  const outs = [];
  for (let j = 0; j < c.outputs.length; j++) outs.push(c.outputs.get(j).toJSON());
  rows.push({index: i, count: c.executionCount, tags: c.getMetadata('tags') || [], outputs: outs});
}
return {status: nb.sessionContext.session ? nb.sessionContext.session.kernel.status : 'none', cells: rows};
"""

# The same notebook's kernel status and whether every code cell has run, without the outputs (cheap to poll).
DONE_JS = """
const nb = window.jupyterapp.shell.currentWidget;
const cells = nb.content.model.cells;
let ran = true;
for (let i = 0; i < cells.length; i++) {
  const c = cells.get(i);
  if (c.type === 'code' && c.executionCount === null) ran = false;
}
return {status: nb.sessionContext.session ? nb.sessionContext.session.kernel.status : 'none', ran: ran};
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """(base URL, folder) of a JupyterLab server on a copy of every notebook."""
    if not shutil.which("chromium") and not shutil.which("chromium-browser") and not os.environ.get("CI"):
        pytest.skip("Chromium is not installed (Debian: apt-get install chromium chromium-driver)")
    root = tmp_path_factory.mktemp("lab") / "notebooks"      # beside it, tests/data: what notebook 12 reads
    root.mkdir()
    for path in NOTEBOOKS.glob("*.ipynb"):
        shutil.copy(path, root / path.name)
    (root.parent / "tests").mkdir()
    (root.parent / "tests" / "data").symlink_to(NOTEBOOKS.parent / "tests" / "data")
    home = tmp_path_factory.mktemp("home")
    env = dict(os.environ, WORKBOOK_QUICK="1", JUPYTER_CONFIG_DIR=str(home / "config"),
               JUPYTER_RUNTIME_DIR=str(home / "runtime"), IPYTHONDIR=str(home / "ipython"),
               JUPYTERLAB_SETTINGS_DIR=str(home / "settings"), JUPYTERLAB_WORKSPACES_DIR=str(home / "ws"))
    port = _free_port()
    command = [sys.executable, "-m", "jupyter", "lab", "--no-browser", f"--port={port}", "--ip=127.0.0.1",
               f"--ServerApp.token={TOKEN}", f"--ServerApp.root_dir={root}", "--LabApp.expose_app_in_browser=True"]
    if os.geteuid() == 0:
        command.append("--allow-root")
    log = open(home / "server.log", "wb")
    server = subprocess.Popen(command, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    base = f"http://127.0.0.1:{port}"
    try:
        for _ in range(120):
            try:
                urllib.request.urlopen(f"{base}/api/status?token={TOKEN}", timeout=2).read()
                break
            except OSError:
                if server.poll() is not None:
                    pytest.fail(f"jupyter lab exited: {(home / 'server.log').read_text()[-2000:]}")
                time.sleep(0.5)
        else:
            pytest.fail("jupyter lab did not start within 60 s")
        yield base, root
    finally:
        os.killpg(server.pid, signal.SIGTERM)   # the server and the kernels it started, nothing else
        try:
            server.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(server.pid, signal.SIGKILL)
            server.wait()
        log.close()


def _wait(predicate, seconds: float, what: str, every: float = 0.2):
    """Poll `predicate` until it returns something true; fail naming `what`. A poll
    costs the browser a few milliseconds, and each wait ends on its condition
    at most `every` seconds late."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(every)
    pytest.fail(f"timed out after {seconds:.0f} s waiting for {what}")


def _run_all(browser, base: str, name: str) -> dict:
    """Open a notebook, Run All, wait for every code cell to finish; return OUTPUTS_JS's answer."""
    browser.get(f"{base}/lab/tree/{name}?token={TOKEN}&reset")   # reset: no earlier notebook's tab restored
    _wait(lambda: browser.execute_script(
        "const w = window.jupyterapp && window.jupyterapp.shell.currentWidget;"
        "return !!(w && w.sessionContext && w.sessionContext.session && w.sessionContext.session.kernel"
        " && w.sessionContext.session.kernel.status === 'idle');"), 90, f"{name}'s kernel")
    _no_dialog_to_come(browser, base, name)
    _start_run_all(browser, name)

    def finished():
        state = browser.execute_script(DONE_JS)
        return state["status"] == "idle" and state["ran"]
    try:
        _wait(finished, RUN_ALL_SECONDS, f"Run All of {name}")
        state = browser.execute_script(OUTPUTS_JS)
    except pytest.fail.Exception:
        state = browser.execute_script(OUTPUTS_JS)
        waiting = [c["index"] for c in state["cells"] if c["count"] is None]
        errors = [(c["index"], o.get("ename"), o.get("evalue")) for c in state["cells"] for o in c["outputs"]
                  if o["output_type"] == "error"]
        pytest.fail(f"Run All of {name} did not finish in {RUN_ALL_SECONDS} s: kernel {state['status']}, code cells not run "
                    f"{waiting[:5]}{'...' if len(waiting) > 5 else ''}, errors {errors}")
    assert all(c["count"] is not None for c in state["cells"]), "Run All stopped early"
    return state


RUN_ALL_STARTED_JS = """
const nb = window.jupyterapp.shell.currentWidget;
const kernel = nb.sessionContext.session && nb.sessionContext.session.kernel;
const cells = nb.content.model.cells;
for (let i = 0; i < cells.length; i++) {
  const c = cells.get(i);
  if (c.type === 'code' && c.executionCount !== null) return true;
}
return !!(kernel && kernel.status === 'busy');
"""


def _start_run_all(browser, name: str, tries: int = 10):
    """Run All once the notebook's context, session and view are ready, and
    again (at most `tries` times, 5 s apart) while no cell has started and
    the kernel stays idle: JupyterLab ignores the command when it comes before
    the notebook is the tracker's current one (a fresh clone's first start,
    where every code cell stayed unrun for 420 s)."""
    browser.set_script_timeout(90)
    browser.execute_async_script(
        "const done = arguments[arguments.length - 1]; const nb = window.jupyterapp.shell.currentWidget;"
        "Promise.all([nb.context.ready, nb.sessionContext.ready, nb.revealed]).then(() => done(true));")
    for _ in range(tries):
        browser.execute_script("window.jupyterapp.commands.execute('notebook:run-all-cells');")
        try:
            _wait(lambda: browser.execute_script(RUN_ALL_STARTED_JS), 5, f"Run All of {name} to start")
            return
        except pytest.fail.Exception:
            continue
    pytest.fail(f"Run All of {name} did not start after {tries} tries")


def _no_dialog_to_come(browser, base: str, name: str):
    """No dialog is open once JupyterLab has restored its layout, and none is
    to come: the one JupyterLab opens by itself after start-up ("Build
    Recommended") follows the server's build status, asked here, rather than
    waited for with a clock. Each wait is for a condition, with a bound."""
    browser.set_script_timeout(90)   # the bound on the promise below
    browser.execute_async_script("const done = arguments[arguments.length - 1];"
                                 "window.jupyterapp.restored.then(() => done(true));")
    config = browser.execute_script("return JSON.parse(document.getElementById('jupyter-config-data').textContent);")
    if config.get("buildAvailable") and config.get("buildCheck"):
        build = json.loads(urllib.request.urlopen(f"{base}/lab/api/build?token={TOKEN}", timeout=30).read())
        assert build["status"] not in ("needed", "building"), f"JupyterLab asks for a build with {name}: {build}"
    assert not browser.find_elements("css selector", ".jp-Dialog"), \
        f"a dialog opened with {name}: {[d.text for d in browser.find_elements('css selector', '.jp-Dialog')]}"


def _check_outputs(state: dict, name: str):
    for cell in state["cells"]:
        errors = [o for o in cell["outputs"] if o["output_type"] == "error"]
        if "raises-exception" not in cell["tags"]:
            assert not errors, f"{name} cell {cell['index']}: {errors[0]['ename']}: {errors[0]['evalue']}"
        for o in cell["outputs"]:
            text = "".join(o.get("text", "")) + "".join(o.get("data", {}).get("text/plain", ""))
            assert "Cloud(points=array" not in text and not text.startswith("np.int64("), \
                f"{name} cell {cell['index']} prints a return value: {text[:80]}"


def _status_text(browser) -> str:
    """The status line under the controls: the Label widget (`plots.live` shows
    one) whose text gives the milliseconds the stages took."""
    return browser.execute_script(
        "const texts = Array.from(document.querySelectorAll('.jupyter-widgets.widget-label'))"
        "  .map(e => e.textContent).filter(t => / ms\\b/.test(t));"
        "return texts.length ? texts[0] : '';")


def _type_into_slider(browser, slider_index: int, value: str):
    """Type `value` into a slider's readout and press Enter, as a learner does."""
    from selenium.webdriver.common.keys import Keys
    readout = browser.find_elements("css selector", ".widget-slider .widget-readout")[slider_index]
    browser.execute_script("arguments[0].scrollIntoView({block: 'center'});", readout)
    readout.click()
    readout.send_keys(Keys.CONTROL, "a")
    readout.send_keys(value, Keys.ENTER)


def _content(png: Path) -> tuple:
    """(share, width, height) of what the meshcat frame shows: the share of its
    pixels that are content, and the part of the frame's width and height that
    the content spans (2nd to 98th percentile of the content pixels' columns
    and rows). The background is a vertical gradient, so each row's own
    background is read off its two ends (the outer 3% of the row, where a
    framed view has no content), and a pixel is content when it is far from
    its row's background. The control panel's black bar at the top is left out."""
    from PIL import Image
    rgb = np.asarray(Image.open(png).convert("RGB"), dtype=float)[30:] / 255
    edge = max(2, rgb.shape[1] // 33)
    background = np.median(np.concatenate([rgb[:, :edge], rgb[:, -edge:]], axis=1), axis=1)   # (rows, 3)
    distance = np.linalg.norm(rgb - background[:, None, :], axis=-1)
    rows, cols = np.nonzero(distance > 0.12)
    if len(rows) < 100:
        return 0.0, 0.0, 0.0
    (r0, r1), (c0, c1) = np.percentile(rows, [2, 98]), np.percentile(cols, [2, 98])
    return len(rows) / distance.size, (c1 - c0) / distance.shape[1], (r1 - r0) / distance.shape[0]


def _check_framing(browser, tmp_path: Path, name: str):
    """The meshcat view shows its content large: it spans at least half the
    frame's width or height and covers at least 4% of its pixels (points are
    drawn apart, so the share stays well below the span)."""
    frame = browser.find_element("css selector", ".jp-OutputArea-output iframe")
    browser.execute_script("arguments[0].scrollIntoView({block: 'start'});", frame)
    shot = tmp_path / f"{name}.png"

    def framed():
        frame.screenshot(str(shot))
        share, width, height = _content(shot)
        return share >= 0.04 and max(width, height) >= 0.5
    try:
        _wait(framed, 40, "the cloud in the meshcat view", every=1.0)
    except pytest.fail.Exception:
        share, width, height = _content(shot)
        pytest.fail(f"{name}: the meshcat view's content covers {share:.1%} of the frame (need 4%) and spans "
                    f"{width:.0%} of its width, {height:.0%} of its height (need 50% of one); screenshot {shot}")


# What a slider's cell shows besides the slider: its labels' and HTML widgets' text, and its pictures.
VIEW_JS = """
const slider = document.querySelectorAll('.widget-slider')[arguments[0]];
const area = slider.closest('.jp-OutputArea') || slider.closest('.jp-Cell');
const parts = [];
area.querySelectorAll('.widget-label, .widget-html-content, .widget-htmlmath-content').forEach(
  e => { if (!e.closest('.widget-slider')) parts.push(e.textContent); });
area.querySelectorAll('img').forEach(e => parts.push(e.src.length + ':' + e.src.slice(-80)));
const target = slider.querySelector('.noUi-target').noUiSlider;   // the slider the readout belongs to
const readout = slider.querySelector('.widget-readout');
return {view: parts.join(' | '), now: String(target.get()), at_max: Number(target.get()) >= target.options.range.max,
        min: target.options.range.min, max: target.options.range.max,
        readout: readout ? (readout.value || readout.textContent) : '',
        name: (slider.querySelector('.widget-label') || slider).textContent.trim().slice(0, 40)};
"""


@pytest.fixture(scope="module")
def browser():
    """One headless Chromium for every notebook (starting one costs seconds of CPU each time)."""
    driver = headless_chromium(1400, 1000)
    yield driver
    driver.quit()


def _shut_down(browser, base: str):
    """Close the notebook's tab and shut its kernel down, so the next notebook
    runs with the cores and memory to itself."""
    try:
        browser.execute_script("window.jupyterapp && window.jupyterapp.commands.execute('application:close-all');")
    except Exception:   # the page may be gone with a failed test; the sessions below are shut down anyway
        pass
    sessions = json.loads(urllib.request.urlopen(f"{base}/api/sessions?token={TOKEN}", timeout=30).read())
    for session in sessions:
        request = urllib.request.Request(f"{base}/api/sessions/{session['id']}?token={TOKEN}", method="DELETE")
        urllib.request.urlopen(request, timeout=30).read()


def _move_every_slider(browser, name: str) -> int:
    """Move each slider of the notebook to an end of its range with the
    keyboard (End, or Home for one already at its maximum), one at a time,
    and wait for its cell's labels or pictures to change and the kernel to
    be idle again. Returns the number of sliders moved."""
    from selenium.webdriver.common.keys import Keys
    count = len(browser.find_elements("css selector", ".widget-slider"))
    for i in range(count):
        before = browser.execute_script(VIEW_JS, i)
        key = Keys.HOME if before["at_max"] else Keys.END
        handle = browser.find_elements("css selector", ".widget-slider")[i].find_element("css selector", ".noUi-handle")
        browser.execute_script("arguments[0].scrollIntoView({block: 'center'}); arguments[0].focus();", handle)
        handle.send_keys(key)

        def changed():
            now = browser.execute_script(VIEW_JS, i)
            moved = now["now"] != before["now"] and now["readout"] != before["readout"]
            return now if moved and now["view"] != before["view"] else None
        try:
            _wait(changed, 120, f"{name}'s slider {i} ({before['name']!r}) to change its cell")
        except pytest.fail.Exception:
            now = browser.execute_script(VIEW_JS, i)
            pytest.fail(f"{name}: slider {i} ({before['name']!r}) moved from {before['readout']} to {now['readout']} "
                        f"(range {before['min']} to {before['max']}) but its cell still shows {now['view'][:200]!r}")
        _wait(lambda: browser.execute_script(DONE_JS)["status"] == "idle", 120, f"{name}'s kernel after slider {i}")
    state = browser.execute_script(OUTPUTS_JS)
    _check_outputs(state, name)
    return count


def _filtering_checks(browser, tmp_path):
    """02: the status line matches the slider after Run All and follows a typed value; the view is framed."""
    assert len(browser.find_elements("css selector", ".widget-slider")) >= 4
    status = _wait(lambda: _status_text(browser), 20, "the sliders' status line")
    assert "leaf 7.5 mm" in status, status          # after Run All the output matches the slider
    _check_framing(browser, tmp_path, "02")
    _type_into_slider(browser, 0, "0.0150")
    _wait(lambda: "leaf 15.0 mm" in _status_text(browser), 30, f"the status to follow the slider: "
          f"{_status_text(browser)!r}")
    assert browser.find_elements("css selector", ".widget-slider .widget-readout")[0].text.startswith("0.0150")


def _clustering_checks(browser, tmp_path):
    """04: the controls' status line, the framed view, and a 6 cm tolerance merging neighbours."""
    status = _wait(lambda: _status_text(browser), 20, "the controls' status line")
    assert "euclidean, tolerance 12.5 mm" in status and ": 8 clusters" in status, status
    _check_framing(browser, tmp_path, "04")
    _type_into_slider(browser, 0, "0.0600")
    _wait(lambda: "tolerance 60.0 mm" in _status_text(browser), 30,
          f"the status to follow the slider: {_status_text(browser)!r}")
    merged = int(_status_text(browser).split(": ")[1].split()[0])
    assert merged < 8, _status_text(browser)     # a 6 cm tolerance merges neighbours


FURTHER_CHECKS = {"02_filtering.ipynb": _filtering_checks, "04_clustering.ipynb": _clustering_checks}


def test_every_notebook_is_listed():
    assert len(NOTEBOOK_NAMES) >= 11 and {"02_filtering.ipynb", "04_clustering.ipynb"} <= set(NOTEBOOK_NAMES)


@pytest.mark.parametrize("name", NOTEBOOK_NAMES)
def test_run_all_then_move_every_slider(lab, browser, tmp_path, name):
    base, _ = lab
    try:
        state = _run_all(browser, base, name)
        _check_outputs(state, name)
        assert not browser.execute_script("return document.body.innerText.includes('Error displaying widget')")
        if name in FURTHER_CHECKS:
            FURTHER_CHECKS[name](browser, tmp_path)
        moved = _move_every_slider(browser, name)
        print(f"{name}: {moved} sliders moved")
    finally:
        _shut_down(browser, base)
