"""The kit in JupyterLab: how the kit starts the server, and how a live 3D view reaches the browser through it.

A student's browser may reach only the Jupyter server's port (a lab machine over an SSH tunnel,
JupyterHub), so a live meshcat view loads through jupyter-server-proxy at ``<base_url>proxy/<port>/``,
behind Jupyter's own login, while meshcat keeps listening on 127.0.0.1. From a plain script, or under
nbmake, no Jupyter server started the kernel and the view keeps meshcat's own address.
"""

from __future__ import annotations

import http.client
import os
import ssl
import sys
from pathlib import Path
from urllib.parse import urlsplit

FIRST_NOTEBOOK = "notebooks/00_start_here.ipynb"
NO_PROXY = ("The live 3D view loads from {url}, which only a browser on this machine reaches: the Jupyter "
            "server at {server} has no jupyter-server-proxy. Install it into that server's environment "
            "(environment.txt pins it) and restart the server; the static view (CellView(...).show() "
            "without live=True) works everywhere.")


# A student's JupyterLab: nbgrader's Validate button only (its instructor tools, the course list and its menu are
# the lecturer's), and no prompt about Jupyter's news over the lesson. JupyterLab reads page_config.json and
# overrides.json from its application settings folder.
STUDENT_SETTINGS = Path(__file__).with_name("student_lab")


def lab_command(port: int, root: Path, first_notebook: str = FIRST_NOTEBOOK, open_browser: bool = False,
                as_root: bool = False, lecturer: bool = False) -> list[str]:
    """The `lab` command's JupyterLab: 127.0.0.1 only, Jupyter's token, opening ``first_notebook`` under ``root``;
    a student's (:data:`STUDENT_SETTINGS`) unless ``lecturer``, which keeps nbgrader's instructor tools."""
    command = [sys.executable, "-m", "jupyterlab", "--ServerApp.ip=127.0.0.1", f"--ServerApp.port={port}",
               f"--ServerApp.root_dir={root}", f"--LabApp.default_url=/lab/tree/{first_notebook}"]
    if not lecturer:
        command.append(f"--LabApp.app_settings_dir={STUDENT_SETTINGS}")
    if not open_browser:
        command.append("--no-browser")
    if as_root:  # containers often run as root; Jupyter refuses it otherwise
        command.append("--allow-root")
    return command


def kernel_server() -> dict | None:
    """The running Jupyter server that started this kernel (its info file: url, base_url, pid), or None."""
    parent = os.environ.get("JPY_PARENT_PID")  # jupyter_client sets it to the launching process
    if not parent:
        return None
    try:
        from jupyter_server.serverapp import list_running_servers
    except ImportError:
        return None
    return next((info for info in list_running_servers() if str(info.get("pid")) == parent), None)


def has_proxy(server: dict, timeout: float = 5.0) -> bool:
    """Whether ``server`` serves jupyter-server-proxy: an anonymous request to its proxy path is sent to the
    login (302) or refused (403); a server without the proxy answers 404 (no trailing slash, or Jupyter
    redirects the unknown path to one without it)."""
    parts = urlsplit(server["url"])
    if parts.scheme == "https":  # the kernel's own machine: its certificate may be self-signed
        context = ssl.create_default_context()
        context.check_hostname, context.verify_mode = False, ssl.CERT_NONE
        connection = http.client.HTTPSConnection(parts.hostname, parts.port, timeout=timeout, context=context)
    else:
        connection = http.client.HTTPConnection(parts.hostname, parts.port, timeout=timeout)
    try:
        connection.request("GET", f"{server['base_url'].rstrip('/')}/proxy/1")
        return connection.getresponse().status != 404
    except OSError:
        return True  # the server cannot be asked from here (e.g. another network namespace): assume the kit's pins
    finally:
        connection.close()


def browser_url(local_url: str) -> str:
    """The address a browser loads a local server's page by: through the Jupyter server's proxy when one
    started this kernel (a path on the Jupyter page's own origin), else ``local_url`` itself. The path,
    with a live view's secret in it, is kept."""
    server = kernel_server()
    if server is None:
        return local_url
    if not has_proxy(server):
        print(NO_PROXY.format(url=local_url, server=server["url"]), file=sys.stderr)
        return local_url
    parts = urlsplit(local_url)
    return f"{server['base_url'].rstrip('/')}/proxy/{parts.port}{parts.path or '/'}"
