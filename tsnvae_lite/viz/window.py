"""Where meshcat commands go: a recorder that makes self-contained HTML, and a loopback server.

meshcat 0.3.2's own server listens on every network interface, its ``static_html()`` needs that
server, and ``wait()`` / ``get_image()`` block forever without a browser. So the kit sends every
command to a :class:`Recorder`, which keeps the scene tree itself (static HTML with no server at
all) and forwards to a live server only when one was asked for: :func:`start_server` runs
meshcat's bridge bound to 127.0.0.1, for this user and this view only (see ``tsnvae_lite.viz.server``),
and stops it when Python exits.
"""

from __future__ import annotations

import atexit
import base64
import os
import subprocess
import sys
import warnings
from pathlib import Path

# pyzmq deprecated the module meshcat's server imports; the warning is meshcat's, not the student's.
warnings.filterwarnings("ignore", message="zmq.eventloop.ioloop is deprecated", category=DeprecationWarning)

import meshcat  # noqa: E402
import umsgpack  # noqa: E402

VIEWER_JS = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"


class _Node(dict):
    """One path of the scene tree: its object, transform, properties and animation, in order."""

    def __init__(self) -> None:
        super().__init__()
        self.object: bytes | None = None
        self.transform: bytes | None = None
        self.properties: list[bytes] = []
        self.animation: bytes | None = None

    def child(self, parts: list[str]) -> "_Node":
        node = self
        for part in parts:
            node = node.setdefault(part, _Node())
        return node

    def walk(self):
        yield self
        for child in self.values():
            yield from child.walk()


class Recorder:
    """A meshcat window that records the scene and forwards to an optional live server."""

    def __init__(self, live: "meshcat.visualizer.ViewerWindow | None" = None) -> None:
        self.tree = _Node()
        self.live = live

    @property
    def web_url(self) -> str | None:
        return self.live.web_url if self.live else None

    def send(self, command) -> None:
        data = command.lower()
        kind, packed = data["type"], umsgpack.packb(data)
        parts = [p for p in data.get("path", "").split("/") if p]
        if kind == "delete":
            if parts:
                self.tree.child(parts[:-1]).pop(parts[-1], None)
            else:
                self.tree = _Node()
        else:
            node = self.tree.child(parts)
            if kind == "set_object":
                node.object, node.properties = packed, []
            elif kind == "set_transform":
                node.transform = packed
            elif kind == "set_property":
                node.properties.append(packed)
            elif kind == "set_animation":
                node.animation = packed
        if self.live:
            self.live.send(command)

    def commands(self) -> list[bytes]:
        out = []
        for node in self.tree.walk():
            out += [c for c in (node.object, *node.properties, node.transform, node.animation) if c is not None]
        return out

    def html(self) -> str:
        """The scene as one HTML page that needs no server: the viewer's script and the scene inline.

        Commands run one after another, synchronously (meshcat's own snapshot fetches them as
        data URLs, which may resolve out of order).
        """
        scene = ",\n".join(f'"{base64.b64encode(c).decode()}"' for c in self.commands())
        return f"""<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>tsnvae-lite: the cell</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script>{VIEWER_JS.read_text()}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
for (const b64 of [{scene}]) {{
  viewer.handle_command_bytearray(Uint8Array.from(atob(b64), c => c.charCodeAt(0)));
}}
</script>
</body>
</html>
"""

    def wait(self) -> None:
        raise RuntimeError("meshcat's wait() blocks until a browser connects, forever in a headless run; "
                           "write the static view with static_html() instead.")

    get_image = wait


def start_server() -> "meshcat.visualizer.ViewerWindow":
    """Start meshcat's bridge on 127.0.0.1 in a child process; it is stopped when Python exits.

    The child makes the view's secret and its private ZeroMQ socket and tells them over its stdout,
    a pipe only this process reads; its ``web_url`` carries the secret.
    """
    from meshcat.visualizer import ViewerWindow

    process = subprocess.Popen([sys.executable, "-u", "-m", "tsnvae_lite.viz.server"], stdout=subprocess.PIPE,
                               stderr=subprocess.DEVNULL, env=os.environ.copy(), start_new_session=True)
    atexit.register(_stop, process)
    urls = {}
    while len(urls) < 2:
        line = process.stdout.readline().decode().strip()
        if not line and process.poll() is not None:
            raise RuntimeError(f"The meshcat server exited with code {process.returncode} before it started; "
                               "run `python -m tsnvae_lite.viz.server` to see why.")
        key, _, value = line.partition("=")
        if key in ("zmq_url", "web_url"):
            urls[key] = value
    window = ViewerWindow(zmq_url=urls["zmq_url"], start_server=False, server_args=[])
    window.server_proc = process
    return window


def _stop(process: subprocess.Popen, grace_s: float = 10.0) -> None:
    """SIGTERM first, so the server removes its socket's folder; SIGKILL if it does not stop."""
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def stop_server(window: "meshcat.visualizer.ViewerWindow") -> None:
    """Stop a server from :func:`start_server` now (meshcat 0.3.2's own ``close()`` is broken)."""
    window.zmq_socket.close(linger=0)
    _stop(window.server_proc)
