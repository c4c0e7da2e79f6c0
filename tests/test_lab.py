"""`make lab` as a reader sees it: JupyterLab opens the chapters as notebooks, and the
explorer of chapter 8 runs in it.

The chapters are MyST Markdown; jupytext's JupyterLab extension opens them as notebooks
(``.jupyter/labconfig`` makes it the default viewer of Markdown) and jupyterlab-myst renders
their admonitions and equations. When the extension fails to load (jupytext 1.19.5-1.19.7 in
JupyterLab 4.5) nothing breaks loudly: the chapters open as plain text. So this test starts
``make lab`` itself, opens its start page in headless chromium and looks at what is there.
The explorer is driven the same way, in a JupyterLab on a scratch folder: its panel must show
(ipywidgets' front end matches the kernel's), Run must simulate, and the figure and the
animation must appear.
"""
import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from test_browser import ARGS, CHROMIUM, pytestmark  # noqa: F401 - skipped without chromium

ROOT = Path(__file__).resolve().parents[1]


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def lab_options(tmp, port):
    return [f"--port={port}", "--no-browser", "--ServerApp.ip=127.0.0.1", "--ServerApp.token=",
            "--ServerApp.password=", f"--LabApp.workspaces_dir={tmp / 'workspaces'}",
            "--LabApp.news_url=None",
            "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate"]


def serve(command, tmp, port):
    """Run ``command`` (a JupyterLab) until the test is done; yield its base URL."""
    env = dict(os.environ, JUPYTER_RUNTIME_DIR=str(tmp / "runtime"))
    log = open(tmp / "lab.log", "w")
    proc = subprocess.Popen(command, cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120
        while True:
            try:
                urllib.request.urlopen(f"{url}/api/status", timeout=2)
                break
            except OSError:
                if proc.poll() is not None or time.monotonic() > deadline:
                    log.flush()
                    pytest.fail("JupyterLab did not start:\n" + (tmp / "lab.log").read_text()[-3000:])
                time.sleep(0.5)
        yield url
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        log.close()


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """``make lab`` on a free port with a fresh workspace; yields its base URL."""
    tmp = tmp_path_factory.mktemp("lab")
    port = free_port()
    yield from serve(["make", "-s", "lab", "LAB_ARGS=" + " ".join(lab_options(tmp, port))],
                     tmp, port)


EXPLORER = """from scooter.faces.widgets import explorer
ex = explorer(backends=["numba"])
ex.controls["t_end"].value = 0.5
ex.controls["roll_rate"].value = 0.2
ex.controls["controller"].value = "lqr"
ex"""


@pytest.fixture(scope="module")
def scratch_lab(tmp_path_factory):
    """JupyterLab (the one of this environment) on a scratch folder holding a notebook that
    shows the explorer; yields its base URL."""
    tmp = tmp_path_factory.mktemp("scratch-lab")
    root = tmp / "root"
    root.mkdir()
    cell = {"cell_type": "code", "execution_count": None, "metadata": {}, "outputs": [],
            "source": EXPLORER}
    nb = {"cells": [cell], "metadata": {"kernelspec": {"name": "python3", "language": "python",
                                                       "display_name": "Python 3"}},
          "nbformat": 4, "nbformat_minor": 5}
    (root / "explore.ipynb").write_text(json.dumps(nb))
    port = free_port()
    jupyter = str(Path(sys.executable).with_name("jupyter"))
    yield from serve([jupyter, "lab", f"--ServerApp.root_dir={root}", *lab_options(tmp, port)]
                     + (["--allow-root"] if os.geteuid() == 0 else []), tmp, port)


@contextlib.contextmanager
def lab_page(url, height):
    """A chromium page on ``url``; yields (page, the console errors and page errors seen)."""
    playwright = pytest.importorskip("playwright.sync_api")
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": height})
            errors = []
            page.on("console", lambda m: m.type == "error" and errors.append(m.text[:300]))
            page.on("pageerror", lambda e: errors.append(f"page error: {e}"))
            page.goto(url)
            yield page, errors
        finally:
            browser.close()


def test_make_lab_opens_the_first_chapter_as_a_rendered_notebook(lab):
    # the start page is chapter 1 (LabApp.default_url)
    with lab_page(f"{lab}/", 900) as (page, errors):
        # a notebook's cells, or the text editor a chapter falls back to
        page.wait_for_selector(".jp-NotebookPanel .jp-Cell, .jp-FileEditor", timeout=90_000)
        time.sleep(3)                     # the extensions that load late report by now
        tab = page.locator('.lm-TabBar-tab.jp-mod-current[data-type="document-title"]').inner_text()
        cells = page.locator(".jp-NotebookPanel .jp-Cell").count()
        myst = page.locator(".jp-NotebookPanel .jp-MarkdownCell .myst").count()   # jupyterlab-myst
        title = page.locator(".jp-NotebookPanel h1").first.inner_text()
        editors = page.locator(".jp-FileEditor").count()
    assert "01_why_escooters.md" in tab
    assert editors == 0, "a chapter opened as plain text: jupytext's extension did not load"
    # JupyterLab draws only the cells in view; the first screen holds three or more
    assert cells >= 3 and myst >= 2, (cells, myst)
    assert title.strip() == "Why e-scooters", title
    assert not errors, errors


def test_the_explorer_runs_in_jupyterlab(scratch_lab):
    from playwright.sync_api import TimeoutError as PlaywrightTimeout
    with lab_page(f"{scratch_lab}/lab/tree/explore.ipynb", 1000) as (page, errors):
        page.wait_for_selector(".jp-NotebookPanel .jp-Cell .jp-InputArea-editor",
                               timeout=90_000)
        # the status bar says "Python 3 (ipykernel) | Idle" once the kernel is connected
        page.wait_for_function("""() => /\\| Idle/.test(
            (document.querySelector('#jp-main-statusbar') || document.body).innerText)""",
                               timeout=90_000)
        for attempt in range(3):      # a run sent while the kernel connects can be lost
            page.click(".jp-NotebookPanel .jp-Cell .jp-InputArea-editor")
            page.keyboard.press("Control+Enter")
            try:
                page.wait_for_selector("text=Rider's controller (chapter 11)", timeout=40_000)
                break
            except PlaywrightTimeout:
                if attempt == 2:
                    raise
        panel = page.locator(".jp-OutputArea-output").first.inner_text()
        page.click("button:has-text('Run')")
        # the first run may compile the backend (a minute on a cold cache); an error in the
        # panel ends the wait at once
        page.wait_for_function("""() => /animation rendered in|Error:|not run/.test(
            document.querySelector('.jp-OutputArea-output').innerText)""", timeout=300_000)
        status = page.locator(".jp-OutputArea-output").first.inner_text()
        images = page.locator(".jp-OutputArea-output img").count()
        players = page.locator(".jp-OutputArea-output iframe, "
                               ".jp-OutputArea-output input[type=range]").count()
        widget_errors = page.locator("text=Error displaying widget").count()
    assert widget_errors == 0
    for label in ("scenario", "rider's controller", "initial roll rate (rad/s)",
                  "steer-torque limit (N m)", "rider mass m8 (kg)", "Baumgarte alpha (1/s)"):
        assert label in panel, label
    assert "simulated 0.5 s of 0.5 s" in status and "animation rendered in" in status, status[-2000:]
    assert images >= 1 and players >= 1, (images, players)
    assert not errors, errors
