"""A class on one machine: the local JupyterHub of hub/jupyterhub_config.py, set up, started and logged into.

`make hub` (``python -m tsnvae_lite hub``), tests/test_hub.py and ``bench/bench_class.py --hub`` share it:
install what the hub needs when it is missing (hub/requirements.txt into this environment, the pinned proxy
by npm into .hub/), lay out its state (the handout; the prepared runs, shared read-only), start it, add and
remove the system users that log in, and log in as one over HTTP (the hub's form, as a browser posts it).
The hub runs the students' servers as their own users, so all of this needs root.
"""

from __future__ import annotations

import grp
import os
import pwd
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

from tsnvae_lite import paths
from tsnvae_lite.teaching import release

CONFIG = paths.ROOT / "hub" / "jupyterhub_config.py"
REQUIREMENTS = paths.ROOT / "hub" / "requirements.txt"
TOOLS = paths.ROOT / ".hub"  # the proxy (node_modules) and, by default, the hub's state
PROXY = TOOLS / "node_modules" / ".bin" / "configurable-http-proxy"
PROXY_VERSION = "5.3.0"
GROUP = "tsnvae-students"  # the config's TSNVAE_HUB_GROUP by default: who may log in


def free_port(count: int = 3) -> int:
    """A port on 127.0.0.1 with the ``count - 1`` above it free too (the hub, its proxy's API, the hub's API)."""
    for _ in range(50):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            first = s.getsockname()[1]
        try:
            for offset in range(1, count):
                with socket.socket() as s:
                    s.bind(("127.0.0.1", first + offset))
            return first
        except OSError:  # taken, or past 65535
            continue
    raise RuntimeError(f"no {count} free ports in a row on 127.0.0.1")


def shared_with_students() -> list[Path]:
    """What every student's server runs from: the kit's environment, its Python, and hub/start.sh."""
    return [Path(sys.prefix) / "bin", Path(os.path.realpath(sys.executable)), Path(sys.base_prefix) / "lib",
            CONFIG.parent / "start.sh"]


def closed_to_students(needed: list[Path]) -> str:
    """The first folder above a path of ``needed`` that other users cannot enter, in a line with the fix; "" when
    the students' servers can reach them all (a kit, or a Python, under /root cannot be reached)."""
    for path in needed:
        for folder in [path, *path.parents]:
            if folder.exists() and not folder.stat().st_mode & 0o001:
                return (f"{folder}: other users cannot enter it, so the students' servers cannot reach {path}; put "
                        f"the kit and its Python where they can (e.g. /opt) or `chmod o+x {folder}`.")
    return ""


def install() -> None:
    """JupyterHub into this environment and the proxy into .hub/, each only when missing."""
    try:
        import jupyterhub  # noqa: F401
    except ImportError:
        subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "-r", str(REQUIREMENTS)], check=True)
    if not PROXY.exists():
        if shutil.which("npm") is None:
            raise FileNotFoundError("npm: not found; install Node.js (apt-get install nodejs npm) for the hub's proxy.")
        subprocess.run(["npm", "install", "--prefix", str(TOOLS), "--no-save", "--no-audit", "--no-fund",
                        f"configurable-http-proxy@{PROXY_VERSION}"], check=True, stdout=subprocess.DEVNULL)


def prepare(state: Path, runs: Path = paths.LESSON_RUNS) -> None:
    """``state`` laid out for the hub: handout/ and runs/ (a copy of the prepared ``runs``) rebuilt from this
    kit, readable by every user and writable by root alone; private/ (the hub's database, secret, log) root's."""
    state.mkdir(parents=True, exist_ok=True)
    for name in ("handout", "runs"):
        shutil.rmtree(state / name, ignore_errors=True)
    release.build(state / "handout")
    if runs.is_dir():
        shutil.copytree(runs, state / "runs", ignore=shutil.ignore_patterns(".*.lock"))
    else:
        (state / "runs").mkdir()
    for top in (state / "handout", state / "runs"):
        for folder, _, names in os.walk(top):
            os.chmod(folder, 0o755)
            for name in names:
                os.chmod(Path(folder) / name, 0o755 if os.access(Path(folder) / name, os.X_OK) else 0o644)
    os.chmod(state, 0o755)
    (state / "private").mkdir(mode=0o700, exist_ok=True)


def _hub(state: Path, port: int) -> tuple[list[str], dict]:
    """The command that runs the hub of hub/jupyterhub_config.py over ``state`` on ``port``, and its environment."""
    return ([sys.executable, "-m", "jupyterhub", "-f", str(CONFIG)],
            {**os.environ, "TSNVAE_HUB_STATE": str(state), "TSNVAE_HUB_PORT": str(port)})


def start(state: Path, port: int, log: Path, test_mode: bool = False) -> subprocess.Popen:
    """The hub on 127.0.0.1:``port`` (and the two ports above), its students' kernels in test mode if asked,
    once it answers; its output goes to ``log``."""
    command, env = _hub(state, port)
    env.pop("TSNVAE_LITE_TEST", None)
    if test_mode:
        env["TSNVAE_LITE_TEST"] = "1"
    with open(log, "w") as out:
        hub = subprocess.Popen(command, cwd=state / "private", env=env, stdout=out, stderr=subprocess.STDOUT)
    import requests

    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if hub.poll() is not None:
            raise RuntimeError(f"the hub stopped at start:\n{log.read_text()[-3000:]}")
        try:
            if requests.get(f"http://127.0.0.1:{port}/hub/api", timeout=5).ok:
                return hub
        except requests.ConnectionError:
            pass
        time.sleep(0.5)
    hub.terminate()
    raise RuntimeError(f"the hub did not answer on port {port} in 120 s:\n{log.read_text()[-3000:]}")


def stop(hub: subprocess.Popen) -> None:
    """Stop the hub; it stops its proxy and the students' servers (JupyterHub.cleanup_servers)."""
    hub.terminate()
    try:
        hub.wait(timeout=60)
    except subprocess.TimeoutExpired:
        hub.kill()
        hub.wait()


def add_student(name: str, password: str) -> None:
    """A new system user ``name`` in the hub's group, with a home and ``password`` (PAM's)."""
    try:
        pwd.getpwnam(name)
    except KeyError:
        pass
    else:
        raise ValueError(f"{name}: a user of that name exists already; give a new name or remove it "
                         f"(userdel -r {name}).")
    subprocess.run(["groupadd", "-f", GROUP], check=True)
    subprocess.run(["useradd", "--create-home", "--groups", GROUP, "--shell", "/bin/bash", name], check=True)
    subprocess.run(["chpasswd"], input=f"{name}:{password}\n", text=True, check=True)


def remove_students(names: list[str]) -> None:
    """Remove the users ``names`` and their homes (after the hub has stopped their servers, and so their
    kernels), and the hub's group once no one is left in it."""
    for name in names:
        subprocess.run(["userdel", "--remove", "--force", name], check=False, stderr=subprocess.DEVNULL)
    try:
        if not grp.getgrnam(GROUP).gr_mem:
            subprocess.run(["groupdel", GROUP], check=False, stderr=subprocess.DEVNULL)
    except KeyError:
        pass


def login(url: str, name: str, password: str):
    """A requests session logged into the hub at ``url`` as ``name`` by the login form, with the hub's
    XSRF token set for its API."""
    import requests

    session = requests.Session()
    session.get(f"{url}/hub/login", timeout=30).raise_for_status()
    xsrf = session.cookies.get("_xsrf", "")
    answer = session.post(f"{url}/hub/login", data={"username": name, "password": password, "_xsrf": xsrf},
                          allow_redirects=False, timeout=60)
    if answer.status_code != 302 or "/hub/login" in answer.headers.get("Location", ""):
        raise PermissionError(f"{name}: the hub refused the login ({answer.status_code})")
    session.headers["X-XSRFToken"] = [c.value for c in session.cookies if c.name == "_xsrf"][-1]  # the login's new one
    return session


def api_token(session, url: str, name: str) -> str:
    """A new API token of the logged-in student ``name`` (for their server's REST API and kernels)."""
    answer = session.post(f"{url}/hub/api/users/{name}/tokens", json={"note": "tsnvae-lite"}, timeout=30)
    answer.raise_for_status()
    return answer.json()["token"]


def start_server(session, url: str, name: str, timeout: float = 240) -> None:
    """Start ``name``'s server through the hub and wait until it is ready."""
    session.post(f"{url}/hub/api/users/{name}/server", timeout=60).raise_for_status()  # 201 ready, 202 pending
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        user = session.get(f"{url}/hub/api/users/{name}", timeout=30).json()
        server = user.get("servers", {}).get("")
        if not server:  # the spawn failed: the hub dropped it
            raise RuntimeError(f"{name}'s server did not start (see the hub's log)")
        if server.get("ready"):
            return
        time.sleep(0.5)
    raise RuntimeError(f"{name}'s server was not ready in {timeout:.0f} s")


def main(port: int) -> int:
    """`make hub`: install, lay out .hub/state, and run the hub in the foreground until Ctrl-C."""
    if os.geteuid() != 0:
        raise SystemExit("error: the class hub starts each student's server as that student: run it as root "
                         "(sudo make hub).")
    install()
    state = TOOLS / "state"
    prepare(state)
    print(f"JupyterHub on http://127.0.0.1:{port}/ for the members of {GROUP} (add one: useradd -m -G {GROUP} NAME "
          f"&& passwd NAME); Ctrl-C stops it.", flush=True)
    command, env = _hub(state, port)
    hub = subprocess.Popen(command, cwd=state / "private", env=env)
    try:
        return hub.wait()
    except KeyboardInterrupt:  # Ctrl-C reached the hub too: let it stop its proxy and the students' servers
        return hub.wait()
