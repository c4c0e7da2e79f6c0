"""`make lab` as a reader sees it: JupyterLab opens the chapters as notebooks.

The chapters are MyST Markdown; jupytext's JupyterLab extension opens them as notebooks
(``.jupyter/labconfig`` makes it the default viewer of Markdown) and jupyterlab-myst renders
their admonitions and equations. When the extension fails to load (jupytext 1.19.5-1.19.7 in
JupyterLab 4.5) nothing breaks loudly: the chapters open as plain text. So this test starts
``make lab`` itself, opens its start page in headless chromium and looks at what is there.
"""
import os
import signal
import socket
import subprocess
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


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """``make lab`` on a free port with a fresh workspace; yields its base URL."""
    tmp = tmp_path_factory.mktemp("lab")
    port = free_port()
    args = (f"--no-browser --port={port} --ServerApp.ip=127.0.0.1 --ServerApp.token= "
            f"--ServerApp.password= --LabApp.workspaces_dir={tmp / 'workspaces'} "
            "--LabApp.news_url=None --LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate")
    env = dict(os.environ, JUPYTER_RUNTIME_DIR=str(tmp / "runtime"))
    log = open(tmp / "lab.log", "w")
    proc = subprocess.Popen(["make", "-s", "lab", f"LAB_ARGS={args}"], cwd=ROOT, env=env,
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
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
                    pytest.fail("make lab did not start:\n" + (tmp / "lab.log").read_text()[-3000:])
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


def test_make_lab_opens_the_first_chapter_as_a_rendered_notebook(lab):
    playwright = pytest.importorskip("playwright.sync_api")
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            errors = []
            page.on("console", lambda m: m.type == "error" and errors.append(m.text[:300]))
            page.on("pageerror", lambda e: errors.append(f"page error: {e}"))
            page.goto(f"{lab}/")               # the start page: chapter 1 (LabApp.default_url)
            # a notebook's cells, or the text editor a chapter falls back to
            page.wait_for_selector(".jp-NotebookPanel .jp-Cell, .jp-FileEditor", timeout=90_000)
            time.sleep(3)                     # the extensions that load late report by now
            tab = page.locator('.lm-TabBar-tab.jp-mod-current[data-type="document-title"]').inner_text()
            cells = page.locator(".jp-NotebookPanel .jp-Cell").count()
            myst = page.locator(".jp-NotebookPanel .jp-MarkdownCell .myst").count()   # jupyterlab-myst
            title = page.locator(".jp-NotebookPanel h1").first.inner_text()
            editors = page.locator(".jp-FileEditor").count()
        finally:
            browser.close()
    assert "01_why_escooters.md" in tab
    assert editors == 0, "a chapter opened as plain text: jupytext's extension did not load"
    # JupyterLab draws only the cells in view; the first screen holds three or more
    assert cells >= 3 and myst >= 2, (cells, myst)
    assert title.strip() == "Why e-scooters", title
    assert not errors, errors
