"""The widget chapters (02-10) in JupyterLab, in a real browser: Run All, press a widget, read
what it shows.

Debian's ``chromium`` is driven by the ``playwright`` package (which never downloads a browser here: it is launched
with ``executable_path``). JupyterLab serves a temporary copy of the chapters on 127.0.0.1 with ``DDPGFD_SIZE=quick``
and is stopped by its PID at the end. For each chapter the test opens the notebook as a fresh clone is opened
(untrusted: the stored widget shows its text form), runs all cells from the Run menu, waits for the kernel to go
idle, changes one value in the widget, presses its button (``dispatch_event("click")``) and waits for the new curve
(an image) and the widget's one-line summary; presses again with another seed, which adds a second run to the
widget's history; types a bad value and checks that it is rejected in one line naming the control by its label;
and finally presses the Clear button.

Chapter 03 is served whole; every other chapter as its widget's slice (``widget_slice``): the setup cell, the
widget's cell and the earlier cells that bind the names it reads. nbval runs every whole chapter already, so the
browser's part is what only a browser shows (the widget, its presses, its messages); on a 2-core machine beside two
training runs the nine cases took 362 s whole and 206 s sliced.

Locally the test is skipped when chromium or playwright is missing; with ``DDPGFD_BROWSER_TEST=required`` (set by
``.ci/run``) a missing browser fails it. ``DDPGFD_BROWSER_SHOTS=<folder>`` keeps a screenshot of each widget.
Timeouts are generous and nothing is timed: a loaded machine runs a chapter 2x slower.
"""

from __future__ import annotations

import ast
import builtins
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from dataclasses import dataclass

import pytest

from ddpgfd_core.book import widgets

pytestmark = pytest.mark.browser

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
REQUIRED = os.environ.get("DDPGFD_BROWSER_TEST", "") == "required"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]
RUN_ALL_TIMEOUT_S = 600
PRESS_TIMEOUT_S = 300
MS = 1000
WIDGET_MIME = "application/vnd.jupyter.widget-view+json"


@dataclass(frozen=True)
class Case:
    chapter: str
    change: tuple[str, str]  # (label, new value) before the good press
    bad: tuple[str, str]  # (label, bad value)
    button: str
    done: str  # text the widget prints when a press has finished
    clear: str
    second: tuple[str, str] = ("seed", "1")  # (label, value) changed before the second press
    full: bool = False  # Run All of the whole chapter; otherwise of its widget's slice (widget_slice)


CASES = [
    Case("02_ddpg_basics", ("env steps", "600"), ("actor learning rate", "-1"), "Train", "final success rate",
         "Clear curves"),
    Case("03_demonstrations_and_prioritized_replay", ("eps_D (demo bonus)", "0.5"), ("mean delta^2, demos", "-1"),
         "Sample", "demo share exact", "Clear bars", full=True),
    Case("04_demo_reward_relabelling", ("env steps", "200"), ("BC weight lambda_bc", "-1"), "Train",
         "final success rate", "Clear curves"),
    Case("05_bc_loss_and_q_filter", ("env steps", "200"), ("BC weight lambda_bc", "-1"), "Train",
         "final success rate", "Clear curves"),
    Case("06_pick_and_place_and_stacking", ("episodes per evaluation", "100"), ("true success rate", "-1"),
         "Simulate", "measured rates sd", "Clear histograms"),
    Case("07_4d_vs_5d_grasping", ("short side (cm)", "6.5"), ("long side (cm)", "-1"), "Measure",
         "width across the fingers", "Clear points", second=("long side (cm)", "13")),
    Case("08_detection_loss", ("updates", "20"), ("detection learning rate", "-1"), "Train", "held-out error after",
         "Clear curves"),
    Case("09_baselines_her_aac_rainbow", ("env steps", "300"), ("goal radius", "-1"), "Train", "final success rate",
         "Clear curves"),
    Case("10_reading_results", ("simulated experiments", "100"), ("test episodes per seed", "-1"), "Simulate",
         "CI of the difference excludes 0 in", "Clear bars"),
]


def _names(source: str) -> tuple[set[str], set[str]]:
    """(names a cell binds, names it reads) of a code cell; of an IPython magic line (``%time x = f()``) the
    statement after the magic counts, a shell line (``!ls``) not at all."""
    code = "\n".join(re.sub(r"^\s*%{1,2}\w+\s*", "", line) for line in source.splitlines()
                     if not line.lstrip().startswith("!"))
    tree = ast.parse(code)
    bound: set[str] = set()
    read: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Name):
            (bound if isinstance(node.ctx, (ast.Store, ast.Del)) else read).add(node.id)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            bound.add(node.name)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            bound |= {(a.asname or a.name).split(".")[0] for a in node.names}
        elif isinstance(node, ast.arg):
            bound.add(node.arg)
    return bound, read - set(dir(builtins))


def widget_slice(nb: dict) -> dict:
    """The notebook cut to what its widget needs: the first code cell (imports, ``book.setup()``), the widget's
    cell, and every earlier code cell that binds a name those read (transitively), in their order; markdown goes.
    A name the slice misses raises in the browser's Run All, which the test reports, so a wrong cut cannot pass."""
    cells = nb["cells"]
    code = [i for i, c in enumerate(cells) if c["cell_type"] == "code"]
    widget = [i for i in code if any(WIDGET_MIME in o.get("data", {}) for o in cells[i].get("outputs", []))]
    assert widget, "the chapter has no stored widget output"
    keep = {code[0], *widget}
    needed: set[str] = set()
    for i in widget:
        needed |= _names("".join(cells[i]["source"]))[1]
    for i in reversed([i for i in code if i < max(widget) and i not in keep]):
        bound, read = _names("".join(cells[i]["source"]))
        if bound & needed:
            keep.add(i)
            needed = (needed - bound) | read
    return {**nb, "cells": [cells[i] for i in sorted(keep)]}


def chromium_path() -> str | None:
    return os.environ.get("DDPGFD_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")


def missing() -> str | None:
    """Why the test cannot run here, or None."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "the playwright package is not installed (pip install -r environment.txt)"
    if chromium_path() is None:
        return "no chromium on PATH (Debian: apt-get install chromium; or set DDPGFD_CHROMIUM)"
    return None


@pytest.fixture(scope="module")
def browser():
    reason = missing()
    if reason:
        if REQUIRED:
            pytest.fail(f"DDPGFD_BROWSER_TEST=required but {reason}")
        pytest.skip(reason)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium_path(), args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def write_json(path: str, data: dict) -> None:
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        json.dump(data, f)


@pytest.fixture(scope="module")
def lab(browser, tmp_path_factory):
    """JupyterLab on 127.0.0.1 serving a copy of the widget chapters; yields (url, folder); stopped by its PID."""
    base = tmp_path_factory.mktemp("lab")
    folder = base / "notebooks"
    folder.mkdir()
    for case in CASES:
        source = os.path.join(ROOT, "notebooks", f"{case.chapter}.ipynb")
        if case.full:
            shutil.copy(source, folder)
        else:
            with open(source) as f:
                write_json(str(folder / f"{case.chapter}.ipynb"), widget_slice(json.load(f)))
    settings = str(base / "settings")
    write_json(f"{settings}/@jupyterlab/notebook-extension/tracker.jupyterlab-settings", {"windowingMode": "none"})
    write_json(f"{settings}/@jupyterlab/apputils-extension/notification.jupyterlab-settings",
               {"fetchNews": "false", "checkForUpdates": False})
    env = dict(os.environ, DDPGFD_SIZE="quick", OMP_NUM_THREADS="1",
               PYTHONPATH=os.pathsep.join(p for p in (ROOT, os.environ.get("PYTHONPATH", "")) if p),
               JUPYTER_CONFIG_DIR=str(base / "config"), JUPYTER_DATA_DIR=str(base / "data"),
               JUPYTER_RUNTIME_DIR=str(base / "runtime"), IPYTHONDIR=str(base / "ipython"))
    port = free_port()
    log = open(base / "jupyterlab.log", "w")
    proc = subprocess.Popen(
        [sys.executable, "-m", "jupyterlab", "--no-browser", "--ServerApp.token=", "--ServerApp.password=",
         f"--port={port}", "--ServerApp.port_retries=0", "--ServerApp.ip=127.0.0.1", "--allow-root",
         f"--ServerApp.root_dir={folder}", "--LabApp.expose_app_in_browser=True",
         f"--LabApp.user_settings_dir={settings}", f"--LabApp.workspaces_dir={base / 'workspaces'}"],
        cwd=str(folder), env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120
        while True:
            if proc.poll() is not None:
                tail = (base / "jupyterlab.log").read_text()[-2000:]
                pytest.fail(f"JupyterLab exited with {proc.returncode}: {tail}")
            try:
                urllib.request.urlopen(f"{url}/api/status", timeout=5)
                break
            except OSError:
                if time.monotonic() > deadline:
                    pytest.fail("JupyterLab did not answer within 120 s")
                time.sleep(0.5)
        yield url, str(folder)
    finally:
        proc.terminate()  # the server shuts its kernels down on SIGTERM
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=30)
        try:  # a kernel left behind is in the server's own process group (start_new_session)
            os.killpg(proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        log.close()


KERNEL_IDLE = """() => {
  const w = window.jupyterapp && window.jupyterapp.shell.currentWidget;
  const k = w && w.sessionContext && w.sessionContext.session && w.sessionContext.session.kernel;
  return !!k && k.status === 'idle';
}"""

ALL_CELLS_RAN = """() => {
  const w = window.jupyterapp.shell.currentWidget;
  const k = w.sessionContext.session && w.sessionContext.session.kernel;
  if (!k || k.status !== 'idle') return false;
  const cells = w.content.model.cells;
  for (let i = 0; i < cells.length; i++) {
    const c = cells.get(i);
    if (c.type === 'code' && (c.executionCount === null || c.executionCount === undefined)) return false;
  }
  return Array.from(document.querySelectorAll('.jp-CodeCell .jp-InputPrompt'))
    .every(p => /\\[\\d+\\]/.test(p.textContent));
}"""

ERROR_OUTPUTS = """() => {
  const cells = window.jupyterapp.shell.currentWidget.content.model.cells, errors = [];
  for (let i = 0; i < cells.length; i++) {
    const c = cells.get(i);
    if (c.type !== 'code') continue;
    for (let j = 0; j < c.outputs.length; j++) {
      const o = c.outputs.get(j).toJSON();
      if (o.output_type === 'error') errors.push(`cell ${i}: ${o.ename}: ${o.evalue}`);
    }
  }
  return errors;
}"""


def stored_widget_text(path: str) -> list[str]:
    """The text/plain of every widget view stored in a notebook file."""
    with open(path) as f:
        nb = json.load(f)
    texts = [o["data"].get("text/plain", "") for c in nb["cells"] if c["cell_type"] == "code" for o in c["outputs"]
             if WIDGET_MIME in o.get("data", {})]
    return ["".join(t) if isinstance(t, list) else t for t in texts]  # nbformat may store text as a list of lines


def control(widget, label: str):
    """The <input> of the control labelled exactly ``label`` in an ipywidgets ``interactive`` ("seed", not
    "seeds per method")."""
    exact = re.compile(rf"^\s*{re.escape(label)}\s*$")
    return widget.locator(".widget-inline-hbox", has=widget.page.locator("label.widget-label", has_text=exact)) \
        .locator("input").first


@pytest.mark.parametrize("case", CASES, ids=[c.chapter[:2] for c in CASES])
def test_widget_chapter_runs_and_its_widget_answers_in_the_browser(lab, browser, case, tmp_path):
    url, folder = lab
    started = time.monotonic()
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    page.set_default_timeout(60 * MS)
    try:
        # a workspace of its own, reset: JupyterLab would otherwise restore the previous case's notebook beside it
        page.goto(f"{url}/lab/workspaces/case{case.chapter[:2]}/tree/{case.chapter}.ipynb?reset")
        page.wait_for_function(KERNEL_IDLE, timeout=180 * MS)

        # before it runs, a fresh copy shows the widget's stored text form (untrusted); the book's is the note
        stored = stored_widget_text(os.path.join(folder, f"{case.chapter}.ipynb"))
        assert stored, f"{case.chapter} has no stored widget output"
        if all(t == widgets.NOTE for t in stored):
            assert page.locator(".jp-OutputArea-output", has_text=widgets.NOTE).count() == len(stored)
        else:
            print(f"{case.chapter}: stored widget text predates the note (re-execute the chapter): {stored[0][:60]}")
        assert page.locator(".widget-interact").count() == 0, "a widget was live before the cells ran"

        page.locator(".lm-MenuBar-itemLabel", has_text="Run").first.click()
        page.locator('.lm-Menu-item[data-command="runmenu:run-all"]').click()
        widget = page.locator(".widget-interact").first
        widget.wait_for(state="visible", timeout=RUN_ALL_TIMEOUT_S * MS)
        page.wait_for_function(ALL_CELLS_RAN, timeout=RUN_ALL_TIMEOUT_S * MS, polling=1000)
        assert page.evaluate(ERROR_OUTPUTS) == [], "a cell raised during Run All"
        ran_all = time.monotonic()

        # a good press: change one value, press, see a figure and the one-line summary appear
        out = widget.locator(":scope > .widget-output")
        box = control(widget, case.change[0])
        box.fill(case.change[1])
        box.press("Enter")
        widget.get_by_role("button", name=case.button, exact=True).dispatch_event("click")
        out.get_by_text(case.done).wait_for(timeout=PRESS_TIMEOUT_S * MS)
        assert out.locator("img").count() >= 1, "no figure in the widget's output after a press"
        text = out.inner_text()
        assert "run 1:" in text and "Not run" not in text and "Traceback" not in text
        widget.scroll_into_view_if_needed()
        shots = os.environ.get("DDPGFD_BROWSER_SHOTS") or str(tmp_path)
        os.makedirs(shots, exist_ok=True)
        widget.screenshot(path=os.path.join(shots, f"{case.chapter}_widget.png"))

        # a second press with another value adds a second run; the first stays in the figure
        box = control(widget, case.second[0])
        box.fill(case.second[1])
        box.press("Enter")
        widget.get_by_role("button", name=case.button, exact=True).dispatch_event("click")
        out.get_by_text("run 2:").wait_for(timeout=PRESS_TIMEOUT_S * MS)
        assert out.locator("img").count() >= 1 and "Not run" not in out.inner_text()
        widget.screenshot(path=os.path.join(shots, f"{case.chapter}_widget_2_runs.png"))
        pressed = time.monotonic()

        # a bad value: rejected in one line that names the control by its label
        box = control(widget, case.bad[0])
        box.fill(case.bad[1])
        box.press("Enter")
        widget.get_by_role("button", name=case.button, exact=True).dispatch_event("click")
        out.get_by_text("Not run:").wait_for(timeout=PRESS_TIMEOUT_S * MS)
        lines = [line for line in out.inner_text().strip().splitlines() if line.strip()]
        assert len(lines) == 1 and lines[0].startswith(f"Not run: {case.bad[0]} = -1"), lines
        assert "is not allowed" in lines[0]

        # the Clear button forgets the earlier run
        widget.get_by_role("button", name=case.clear, exact=True).dispatch_event("click")
        out.get_by_text("Cleared 2 earlier runs").wait_for(timeout=PRESS_TIMEOUT_S * MS)
        print(f"{case.chapter}: run all {ran_all - started:.0f} s, two presses {pressed - ran_all:.0f} s, "
              f"total {time.monotonic() - started:.0f} s; saw: {text.strip().splitlines()[-1]!r}; {lines[0]!r}")
        page.evaluate("() => window.jupyterapp.shell.currentWidget.sessionContext.shutdown()")
    finally:
        page.close()


def test_the_widget_slice_keeps_the_setup_and_what_the_widget_reads() -> None:
    def cell(source: str, widget: bool = False) -> dict:
        outputs = [{"output_type": "display_data", "data": {WIDGET_MIME: {}, "text/plain": "w"}}] if widget else []
        return {"cell_type": "code", "source": source, "outputs": outputs}

    cells = [cell("from lib import book\nsize = book.setup()"), {"cell_type": "markdown", "source": "text"},
             cell("a = 1"), cell("unused = 2"), cell("%time c = a + 1"), cell("def f(x):\n    return x"),
             cell("book.widget(f(c), len([1]))", widget=True), cell("after = c")]
    kept = [c["source"] for c in widget_slice({"cells": cells, "metadata": {}})["cells"]]
    assert kept == ["from lib import book\nsize = book.setup()", "a = 1", "%time c = a + 1", "def f(x):\n    return x",
                    "book.widget(f(c), len([1]))"]
