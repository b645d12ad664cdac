"""A class on one machine: JupyterHub for the students of one group, each student's server their own system user's.

Start it as root from the kit's folder with `make hub` (it installs hub/requirements.txt and the proxy, and
builds the handout), or `.venv/bin/python -m jupyterhub -f hub/jupyterhub_config.py`. Everything listens on
127.0.0.1 only: the hub on TSNVAE_HUB_PORT (default 8000), its proxy's API and the hub's own API on the two
ports above it; students reach it through an SSH tunnel or a TLS front end the lecturer puts before it.

- Who logs in: PAM, the machine's own accounts and passwords, for the members of TSNVAE_HUB_GROUP (default
  tsnvae-students). The accounts are the ones the spawner runs the servers as, so there is no second list of
  users to keep in step, and no password in this file (a DummyAuthenticator's shared password would let
  one student log in as another). `useradd -m -G tsnvae-students NAME && passwd NAME` adds a student.
- Their servers: jupyterhub's LocalProcessSpawner, which starts each student's server as that student's
  system user (it needs root), in the kit's environment (the one this hub runs from), through hub/start.sh,
  the class image's entry point: the first start copies the handout into ~/tsnvae-lite, closes the home to
  others, and links the prepared runs, which stay root's and read-only. The kernels import the student's
  own copy (PYTHONPATH), as on the image.
- TSNVAE_LITE_TEST=1 in the hub's environment reaches the students' kernels (test mode: short runs).

The hub's state is in TSNVAE_HUB_STATE (default .hub/state in the kit's folder): handout/ and runs/, open to
read, and private/ (database, cookie secret), root's; tsnvae_lite/classhub.py lays it out, the proxy in .hub/.
"""

import os
import pwd
import sys
from pathlib import Path

from tsnvae_lite import classhub

c = get_config()  # noqa: F821 (jupyterhub's config loader defines it)

ROOT = Path(__file__).resolve().parents[1]
ENVIRONMENT = Path(sys.prefix)  # the kit's environment, with jupyterhub in it: the hub's and every student's
STATE = Path(os.environ.get("TSNVAE_HUB_STATE", ROOT / ".hub" / "state"))
PROXY = ROOT / ".hub" / "node_modules" / ".bin" / "configurable-http-proxy"
PORT = int(os.environ.get("TSNVAE_HUB_PORT", "8000"))
GROUP = os.environ.get("TSNVAE_HUB_GROUP", "tsnvae-students")
HANDOUT, SHARED_RUNS = STATE / "handout", STATE / "runs"


for needed in (PROXY, HANDOUT, STATE / "private"):
    if not needed.exists():
        raise SystemExit(f"{needed}: missing; run `make hub` in {ROOT} (it installs the proxy and builds the handout).")
closed = classhub.closed_to_students([*classhub.shared_with_students(), HANDOUT])
if closed:
    raise SystemExit(closed)

c.JupyterHub.ip = "127.0.0.1"
c.JupyterHub.port = PORT
c.JupyterHub.hub_ip = "127.0.0.1"
c.JupyterHub.hub_port = PORT + 2
c.ConfigurableHTTPProxy.api_url = f"http://127.0.0.1:{PORT + 1}"
c.ConfigurableHTTPProxy.command = [str(PROXY)]
c.ConfigurableHTTPProxy.pid_file = str(STATE / "private" / "proxy.pid")
c.JupyterHub.db_url = f"sqlite:///{STATE / 'private' / 'jupyterhub.sqlite'}"
c.JupyterHub.cookie_secret_file = str(STATE / "private" / "jupyterhub_cookie_secret")
c.JupyterHub.pid_file = str(STATE / "private" / "jupyterhub.pid")

c.JupyterHub.authenticator_class = "pam"
c.PAMAuthenticator.allowed_groups = {GROUP}
c.PAMAuthenticator.open_sessions = False  # no login session (utmp, systemd) for a web login

c.JupyterHub.spawner_class = "jupyterhub.spawner.LocalProcessSpawner"
c.Spawner.cmd = [str(ROOT / "hub" / "start.sh"), str(ENVIRONMENT / "bin" / "jupyterhub-singleuser")]
c.Spawner.notebook_dir = "~"
c.Spawner.default_url = "/lab/tree/tsnvae-lite/notebooks/00_start_here.ipynb"
# a student's JupyterLab, as `make lab` opens it: nbgrader's Validate only, no news prompt (viz/jupyter.py)
c.Spawner.args = [f"--LabApp.app_settings_dir={HANDOUT / 'tsnvae_lite' / 'viz' / 'student_lab'}"]
c.Spawner.env_keep = ["LANG", "LC_ALL", "TSNVAE_LITE_TEST"]
c.Spawner.environment = {
    "PATH": f"{ENVIRONMENT / 'bin'}:/usr/local/bin:/usr/bin:/bin",
    "PYTHONPATH": lambda spawner: str(Path(pwd.getpwnam(spawner.user.name).pw_dir) / "tsnvae-lite"),
    "TSNVAE_LITE_HANDOUT": str(HANDOUT),
    "TSNVAE_LITE_SHARED_RUNS": str(SHARED_RUNS),
    "MUJOCO_GL": "egl",
}
c.Spawner.start_timeout = 180  # a busy 2-core machine starts several students' servers at once
c.Spawner.http_timeout = 180
