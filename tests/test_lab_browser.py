"""JupyterLab in a real browser: lessons 01 and 02 run from the token URL, their widgets and live 3D render.

The kit's JupyterLab (the `lab` command's settings, in test mode) serves copies of the two complete
lessons; Debian's Chromium, headless and driven by Playwright (no browser is downloaded), opens each
by its token URL and runs all cells from the Run menu, as a student would. Screenshots are kept in the
test's temporary folder and a failure prints their paths. Skips without Chromium or Playwright on a
student's machine; under CI (CI=true) either missing fails.
"""

from __future__ import annotations

import http.client
import http.server
import json
import os
import re
import secrets
import shutil
import socket
import subprocess
import threading
import time
from pathlib import Path
from types import SimpleNamespace
from urllib.parse import urlsplit

import numpy as np
import pytest

from tsnvae_lite.paths import SOLUTIONS
from tsnvae_lite.viz import browser, jupyter
from tsnvae_lite.viz.window import Recorder, start_server, stop_server

try:
    from playwright.sync_api import sync_playwright
except ImportError:
    sync_playwright = None

pytestmark = pytest.mark.xdist_group("lab-browser")  # one JupyterLab for the module
LESSONS = ("01_the_cell.ipynb", "02_gelsight_sensor_model.ipynb")
RUN_TIMEOUT_S = 600  # a lesson's run-all in test mode, with room for a slow machine
VIEWPORT = {"width": 1280, "height": 900}
if browser.find_chromium() is None:
    MISSING = f"no Chromium on this machine ({browser.INSTALL})"
elif sync_playwright is None:
    MISSING = "no Playwright for Python (environment.txt pins it: make test installs it)"
else:
    MISSING = ""
if MISSING:
    if os.environ.get("CI"):
        pytest.fail(f"CI must run the JupyterLab browser test: {MISSING}", pytrace=False)
    pytest.skip(MISSING, allow_module_level=True)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _get(port: int, path: str, token: str | None = None) -> tuple[int, str]:
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    try:
        connection.request("GET", path, headers={"Authorization": f"token {token}"} if token else {})
        response = connection.getresponse()
        return response.status, response.read().decode(errors="replace")
    finally:
        connection.close()


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """The kit's JupyterLab on a free port over copies of the two lessons, its state kept in a temporary folder."""
    folder = tmp_path_factory.mktemp("lab")
    root = folder / "lessons"
    root.mkdir()
    for name in LESSONS:
        shutil.copy(SOLUTIONS / name, root / name)
    port, token = _free_port(), secrets.token_hex(16)
    command = jupyter.lab_command(port, root, LESSONS[0], as_root=os.getuid() == 0) + [
        f"--IdentityProvider.token={token}", f"--LabApp.workspaces_dir={folder / 'workspaces'}",
        f"--LabApp.user_settings_dir={folder / 'settings'}"]
    env = {**os.environ, "TSNVAE_LITE_TEST": "1", "JUPYTER_RUNTIME_DIR": str(folder / "runtime"),
           "PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD": "1"}
    env.pop("MPLBACKEND", None)  # the kernel's inline backend draws the plots into the page
    log = folder / "lab.log"
    with open(log, "w") as out:
        server = subprocess.Popen(command, stdout=out, stderr=subprocess.STDOUT, env=env)
    try:
        for _ in range(240):
            assert server.poll() is None, log.read_text()
            try:
                if _get(port, "/api/status", token)[0] == 200:
                    break
            except OSError:
                pass
            time.sleep(0.5)
        else:
            pytest.fail(f"JupyterLab did not answer on port {port}: {log.read_text()[-2000:]}")
        yield SimpleNamespace(port=port, token=token, root=root, folder=folder, log=log, url=f"http://127.0.0.1:{port}",
                              query=f"&token={token}", get=lambda path: _get(port, path, token))
    finally:
        server.terminate()
        server.wait(timeout=60)


@pytest.fixture(scope="module")
def chromium():
    flags = [f for f in browser.FLAGS if f not in ("--headless", "--virtual-time-budget=10000")]
    with sync_playwright() as p:
        instance = p.chromium.launch(executable_path=browser.find_chromium(), args=flags)
        yield instance
        instance.close()


def _shoot(target, folder: Path, name: str, shots: list[Path]) -> np.ndarray:
    from PIL import Image

    path = folder / f"{name}.png"
    target.screenshot(path=str(path))
    shots.append(path)
    return np.asarray(Image.open(path).convert("RGB")).astype(int)


def _kernel_state(lab, lesson: str) -> str | None:
    """The execution state of ``lesson``'s kernel from the server's sessions API, or None before it has one."""
    status, body = lab.get("/api/sessions")
    sessions = [s for s in json.loads(body) if s.get("path", "").endswith(lesson)] if status == 200 else []
    return sessions[0]["kernel"]["execution_state"] if sessions else None


def _run_all(lab, page, lesson: str, shots: list[Path]):
    """Open ``lesson`` (a path under the server's root) at ``lab.url`` (a JupyterLab, or a student's server
    on the hub), run all cells from the Run menu, and wait until every cell has run."""
    _start_run_all(lab, page, lesson)
    return _wait_run_all(lab, page, lesson, shots)


def _start_run_all(lab, page, lesson: str) -> None:
    """Open ``lesson`` and, once its kernel is idle, click Run All Cells. Each lesson opens in a workspace of
    its own, reset, so the page does not restore (and re-save) another lesson."""
    page.goto(f"{lab.url}/lab/workspaces/{Path(lesson).stem}/tree/{lesson}?reset{lab.query}")
    deadline = time.monotonic() + 120
    while _kernel_state(lab, lesson) != "idle":  # the notebook's own kernel started
        assert time.monotonic() < deadline, f"{lesson}'s kernel did not start: {lab.log.read_text()[-3000:]}"
        time.sleep(0.5)
    page.wait_for_selector("#jp-main-statusbar >> text=Idle", timeout=60_000)
    page.click("li.lm-MenuBar-item >> text=Run")
    page.click("li.lm-Menu-item >> text=Run All Cells")


def _wait_run_all(lab, page, lesson: str, shots: list[Path]):
    """Wait until every cell of ``lesson`` has run; the page's notebook panel. The wait ends early, with what
    the page shows, when a dialog blocks the page or the kernel stays idle with cells still unrun (an error
    stops Run All)."""
    panel = page.locator(".jp-NotebookPanel:not(.lm-mod-hidden)")
    prompts = panel.locator(".jp-CodeCell .jp-InputArea-prompt")
    deadline, idle_since, blocked = time.monotonic() + RUN_TIMEOUT_S, None, ""
    while time.monotonic() < deadline:
        texts = prompts.all_text_contents()
        if texts and all(re.fullmatch(r"\[\d+\]:", t) for t in texts):
            break
        if page.locator(".jp-Dialog").count():
            blocked = page.locator(".jp-Dialog").first.text_content()
            break
        stalled = "[*]:" not in texts and _kernel_state(lab, lesson) == "idle"
        idle_since = (idle_since or time.monotonic()) if stalled else None
        if idle_since and time.monotonic() - idle_since > 10:
            break
        time.sleep(0.5)
    _shoot(page, lab.folder, f"{Path(lesson).name}-after-run-all", shots)
    errors = [t for t in panel.locator(".jp-OutputArea-output").all_text_contents() if "Traceback" in t]
    assert not errors, f"{lesson} printed an error:\n{errors[0][-3000:]}"
    assert not blocked, f"a dialog blocked {lesson}: {blocked}"
    assert texts and all(re.fullmatch(r"\[\d+\]:", t) for t in texts), f"not every cell ran: {texts}"
    return panel


@pytest.fixture
def page(chromium):
    """A new browser page, closed after the test so that one lesson's page does not act on the next."""
    opened = chromium.new_page(viewport=VIEWPORT)
    yield opened
    opened.close()


@pytest.fixture
def shots(request):
    """Screenshots a test took; their paths are printed when it fails."""
    taken: list[Path] = []
    yield taken
    report = getattr(request.node, "report_call", None)  # kept by tests/conftest.py
    if report is not None and report.failed:
        print("screenshots:", *map(str, taken), sep="\n  ")


def _live_view_draws(chromium, panel, prefix: str, folder: Path, shots: list[Path]) -> str:
    """The source of ``panel``'s live view, once its frame, loaded from ``prefix``proxy/<port>/, shows meshcat's
    viewer with a scene drawn (its pixels differ from an empty scene's)."""
    sources = [f.get_attribute("src") for f in panel.locator("iframe[src]").all()]
    live = [s for s in sources if s.startswith(f"{prefix}proxy/")]
    assert live, f"the live view is not loaded through the Jupyter server's proxy: iframe sources {sources}"
    frame = panel.locator(f'iframe[src="{live[0]}"]')
    frame.scroll_into_view_if_needed()
    try:  # meshcat's viewer, not an error page
        frame.content_frame.locator("#meshcat-pane canvas").wait_for(timeout=60_000)
    except Exception as err:
        _shoot(frame, folder, "live-view", shots)
        raise AssertionError(f"no meshcat viewer in the live view's frame ({live[0]})") from err
    box = frame.bounding_box()
    empty_page = chromium.new_page(viewport={"width": int(box["width"]), "height": int(box["height"])})
    empty_page.set_content(Recorder().html())  # meshcat with nothing sent: what a view that got no scene shows
    empty_page.wait_for_selector("canvas")
    time.sleep(2)
    empty = _shoot(empty_page, folder, "empty-scene", shots)
    empty_page.close()
    changed = 0.0
    for attempt in range(30):  # the scene arrives over the websocket, through the proxy
        drawn = _shoot(frame, folder, f"live-view-{attempt}", shots)
        size = min(drawn.shape[0], empty.shape[0]), min(drawn.shape[1], empty.shape[1])
        difference = np.abs(drawn[:size[0], :size[1]] - empty[:size[0], :size[1]]).max(axis=-1)
        changed = float((difference > 40).mean())
        if changed > 0.2:
            break
        time.sleep(1)
    assert changed > 0.2, f"the live view looks like an empty meshcat scene ({changed:.1%} of its pixels differ)"
    return live[0]


def test_lesson_01_runs_and_its_live_view_draws_through_the_jupyter_url(lab, chromium, page, shots):
    panel = _run_all(lab, page, LESSONS[0], shots)
    _live_view_draws(chromium, panel, "/", lab.folder, shots)


def test_a_students_lab_shows_validate_and_neither_instructor_tools_nor_the_news_prompt(lab, page, shots):
    page.goto(f"http://127.0.0.1:{lab.port}/lab/tree/{LESSONS[1]}?token={lab.token}")
    page.wait_for_selector("#jp-main-statusbar >> text=Idle", timeout=60_000)
    page.get_by_text("Validate").first.wait_for(timeout=30_000)  # nbgrader's button for the student
    time.sleep(3)  # the news prompt, where it is on, shows within a second or two of the page
    _shoot(page, lab.folder, "student-lab", shots)
    menus = page.locator("#jp-menu-panel .lm-MenuBar-itemLabel").all_text_contents()
    tabs = [t.get_attribute("title") or "" for t in page.locator(".jp-SideBar .lm-TabBar-tab").all()]
    assert "Nbgrader" not in menus and "File" in menus, menus
    assert not [t for t in tabs if "Create Assignment" in t] and tabs, tabs
    assert not page.locator(".Toastify__toast").all_text_contents()


def test_lesson_02_runs_and_its_sliders_move_the_plot(lab, page, shots):
    panel = _run_all(lab, page, LESSONS[1], shots)
    widget = panel.locator(".widget-interact").first
    try:
        widget.wait_for(timeout=30_000)
    except Exception as err:
        raise AssertionError("lesson 02's sliders did not render (is the ipywidgets extension enabled?)") from err
    widget.scroll_into_view_if_needed()
    sliders = widget.locator(".widget-slider")
    assert sliders.count() == 3, f"expected the x, y and tilt sliders, found {sliders.count()}"
    plot = widget.locator(".widget-output img").first
    before = plot.get_attribute("src")
    _shoot(widget, lab.folder, "widget-before", shots)
    sliders.first.locator(".noUi-handle").focus()
    page.keyboard.press("ArrowRight")  # x_mm one step, 0.1 mm
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and plot.get_attribute("src") == before:
        time.sleep(0.5)
    _shoot(widget, lab.folder, "widget-after", shots)
    assert widget.locator(".widget-readout").first.text_content().strip() == "0.10"
    assert plot.get_attribute("src") != before, "moving the x slider did not redraw the tactile image"


def test_the_proxy_path_asks_for_jupyters_login_and_the_views_secret(lab):
    window = start_server()
    try:
        parts = urlsplit(window.web_url)
        view = f"/proxy/{parts.port}{parts.path}"  # /proxy/<port>/<secret>/static/
        status, body = _get(lab.port, view)
        assert status in (302, 403) and "MeshCat" not in body, (status, body[:300])
        status, body = _get(lab.port, view, lab.token)
        assert status == 200 and "MeshCat.Viewer" in body, (status, body[:300])
        status, body = _get(lab.port, f"/proxy/{parts.port}/static/", lab.token)  # logged in, without the secret
        assert status == 404 and "MeshCat" not in body, (status, body[:300])
        assert jupyter.has_proxy({"url": f"http://127.0.0.1:{lab.port}/", "base_url": "/"})
    finally:
        stop_server(window)


def test_a_server_without_the_proxy_is_told_apart():
    class NotFound(http.server.BaseHTTPRequestHandler):
        def do_GET(self):
            self.send_error(404)

        def log_message(self, *args):
            pass

    server = http.server.HTTPServer(("127.0.0.1", 0), NotFound)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        assert not jupyter.has_proxy({"url": f"http://127.0.0.1:{server.server_port}/", "base_url": "/"})
    finally:
        server.shutdown()
