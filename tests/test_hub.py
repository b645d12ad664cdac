"""A class on a real JupyterHub: two students log in, each runs lesson 01 in their own server, and neither reaches
the other.

The hub is hub/jupyterhub_config.py as `make hub` starts it (tsnvae_lite/classhub.py): PAM logins, each
student's server run by LocalProcessSpawner as their own system user through hub/start.sh, in test mode.
The test makes the system users student1 and student2 (removed after), logs each in through the hub's
form in headless Chromium (as tests/test_lab_browser.py drives it), runs their own copy of lesson 01 and
sees its live 3D view through /user/<name>/proxy/<port>/. Then student2 tries student1's server, files,
kernels and live view through the hub, and the view's raw port; and edits their own copy. Needs root
(the spawner switches users); skips otherwise.
"""

from __future__ import annotations

import grp
import os
import pwd
import secrets
import shutil
import subprocess
import tempfile
from pathlib import Path
from types import SimpleNamespace

import psutil
import pytest

if os.geteuid() != 0:
    pytest.skip("the hub runs each student's server as that student's system user, which needs root",
                allow_module_level=True)

from tests.test_lab_browser import VIEWPORT, _live_view_draws, _start_run_all, _wait_run_all, chromium, shots  # noqa: E402, F401
from tsnvae_lite import classhub  # noqa: E402

CLOSED = classhub.closed_to_students(classhub.shared_with_students())
if CLOSED:  # e.g. a Python under /root: no student's server could start
    pytest.skip(CLOSED, allow_module_level=True)

pytestmark = pytest.mark.xdist_group("hub")  # one hub, two students, for the module
STUDENTS = ("student1", "student2")
LESSON = "tsnvae-lite/notebooks/01_the_cell.ipynb"
SHARED_RUN = "a-prepared-run"  # a stand-in for a run `lessons prepare` leaves, shared read-only


def _as(name: str, command: str) -> subprocess.CompletedProcess:
    """``command`` run by the shell as the system user ``name``, in their home."""
    return subprocess.run(["runuser", "-u", name, "--", "sh", "-c", f"cd && {command}"], capture_output=True, text=True)


def _owners(program: str) -> set[str]:
    """The users whose processes run ``program``."""
    return {p.info["username"] for p in psutil.process_iter(["username", "cmdline"])
            if any(program in part for part in p.info["cmdline"] or ())}


def _leftover(name: str) -> bool:
    """Whether ``name`` is a user this test made and an earlier, interrupted run left."""
    try:
        return name in grp.getgrnam(classhub.GROUP).gr_mem
    except KeyError:
        return False


@pytest.fixture(scope="module")
def hub():
    classhub.install()
    state = Path(tempfile.mkdtemp(prefix="tsnvae-hub-"))  # not pytest's temporary folder: root's alone
    prepared = state / "prepared"
    (prepared / SHARED_RUN).mkdir(parents=True)
    (prepared / SHARED_RUN / "history.json").write_text('{"steps": []}\n')
    classhub.prepare(state, prepared)
    passwords = {name: secrets.token_urlsafe(12) for name in STUDENTS}
    classhub.remove_students([name for name in STUDENTS if _leftover(name)])
    port = classhub.free_port()
    log = state / "private" / "hub.log"
    process, added = None, []
    try:
        for name in STUDENTS:  # a user of that name who is not this test's stops it here, untouched
            classhub.add_student(name, passwords[name])
            added.append(name)
        process = classhub.start(state, port, log, test_mode=True)
        yield SimpleNamespace(url=f"http://127.0.0.1:{port}", state=state, log=log, passwords=passwords, seen={})
    finally:
        if process is not None:
            classhub.stop(process)
        classhub.remove_students(added)
        shutil.rmtree(state, ignore_errors=True)


def _server(hub, context, name: str, folder: Path) -> SimpleNamespace:
    """``name``'s server on the hub as _run_all drives it, its API called with the browser's cookies."""
    url = f"{hub.url}/user/{name}"

    def get(path: str) -> tuple[int, str]:
        answer = context.request.get(url + path)
        return answer.status, answer.text()

    return SimpleNamespace(url=url, query="", get=get, folder=folder, log=hub.log)


def test_each_student_logs_in_runs_their_own_lesson_01_and_sees_its_live_view(hub, chromium, shots,  # noqa: F811
                                                                              tmp_path):  # the imported fixtures
    servers = {}
    for name in STUDENTS:  # both log in, then both run the lesson at once, as a class does
        context = chromium.new_context(viewport=VIEWPORT)
        page = context.new_page()
        page.goto(f"{hub.url}/hub/login")
        page.fill("#username_input", name)
        page.fill("#password_input", hub.passwords[name])
        page.click("#login_submit")
        page.wait_for_url(f"**/user/{name}/lab/**", timeout=240_000)  # the hub spawned the server and sent us there
        servers[name] = SimpleNamespace(context=context, page=page,
                                        lab=_server(hub, context, name, tmp_path / name))
        _start_run_all(servers[name].lab, page, LESSON)
    for name, server in servers.items():
        panel = _wait_run_all(server.lab, server.page, LESSON, shots)
        server.live = _live_view_draws(chromium, panel, f"/user/{name}/", server.lab.folder, shots)
        hub.seen[name] = server
        menus = server.page.locator("#jp-menu-panel .lm-MenuBar-itemLabel").all_text_contents()
        assert "Nbgrader" not in menus and "File" in menus, f"{name}'s JupyterLab is not a student's: {menus}"
        servers_, kernels = _owners("jupyterhub-singleuser"), _owners("ipykernel_launcher")
        assert name in servers_ and "root" not in servers_, f"the students' servers run as {servers_}"
        assert name in kernels, f"no kernel runs as {name}: the kernels run as {kernels}"
        assert pwd.getpwuid(Path(f"/home/{name}/tsnvae-lite").stat().st_uid).pw_name == name


def test_student2_reaches_none_of_student1s_server_files_kernels_or_view_and_edits_only_their_own(hub):
    if set(hub.seen) != set(STUDENTS):
        pytest.fail("needs both students' servers from the test before it", pytrace=False)
    one, two = hub.seen["student1"], hub.seen["student2"]
    # Through the hub, with student2's browser: student1's server page, files and kernels refused.
    assert two.page.goto(f"{hub.url}/user/student1/lab").status == 403
    for path in ("/api/contents/tsnvae-lite/notebooks", "/api/kernels", "/api/sessions"):
        assert one.context.request.get(f"{hub.url}/user/student1{path}").status == 200, path
        assert two.context.request.get(f"{hub.url}/user/student1{path}").status == 403, path
    # With student2's own API token: their server answers, student1's (its files, kernels, live view) does not.
    session = classhub.login(hub.url, "student2", hub.passwords["student2"])
    token = {"Authorization": f"token {classhub.api_token(session, hub.url, 'student2')}"}
    assert session.get(f"{hub.url}/user/student2/api/contents/tsnvae-lite", headers=token).status_code == 200
    for path in ("/api/contents/tsnvae-lite/notebooks/01_the_cell.ipynb", "/api/kernels"):
        assert session.get(f"{hub.url}/user/student1{path}", headers=token).status_code == 403, path
    view = session.get(hub.url + one.live, headers=token)
    assert view.status_code == 403 and "MeshCat" not in view.text
    assert "MeshCat" in one.context.request.get(hub.url + one.live).text()  # its owner sees it
    # The view's own port, which any local user can connect to: nothing without the secret.
    port = int(one.live.split("/proxy/")[1].split("/")[0])
    for path in ("/static/", "/not-the-secret/static/"):
        raw = _as("student2", f"python3 -c \"import urllib.request as u; u.urlopen('http://127.0.0.1:{port}{path}')\"")
        assert raw.returncode != 0 and "404" in raw.stderr, (path, raw.stderr[-300:])
    # student1's home, where the notebook with the secret in its output lies, is closed to student2.
    assert _as("student2", f"cat /home/student1/{LESSON}").returncode != 0
    # An edit of student2's reaches neither student1's copy, the handout, nor the shared runs.
    library = "tsnvae-lite/tsnvae_lite/__init__.py"
    assert _as("student2", f"echo 'EDITED = True' >> {library}").returncode == 0
    assert "EDITED" in Path(f"/home/student2/{library}").read_text()
    assert "EDITED" not in Path(f"/home/student1/{library}").read_text()
    assert "EDITED" not in (hub.state / "handout" / "tsnvae_lite" / "__init__.py").read_text()
    shared = f"tsnvae-lite/runs/lessons/{SHARED_RUN}/history.json"
    assert Path(f"/home/student2/{shared}").resolve() == hub.state / "runs" / SHARED_RUN / "history.json"
    assert _as("student2", f"echo edited >> {shared}").returncode != 0
    assert _as("student2", f"touch tsnvae-lite/runs/lessons/{SHARED_RUN}/new").returncode != 0
    assert (hub.state / "runs" / SHARED_RUN / "history.json").read_text() == '{"steps": []}\n'
