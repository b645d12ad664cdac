"""`python -m tsnvae_lite.viz.server`: meshcat's bridge, on 127.0.0.1 and for the view's owner only.

meshcat 0.3.2's bridge answers anyone who reaches its ports (its websocket sends the whole scene,
its ZeroMQ socket takes ``get_scene`` and ``delete``), and on a class server every student is a local
user. So the web side (page, script, websocket) answers only under ``/<secret>/``, a per-view secret
that only the kernel learns (over this process's stdout pipe, never a command line), compared in
constant time; any other path is a 404. ZeroMQ listens on an ``ipc://`` socket in a folder that only
this user may enter (``mkdtemp`` makes it 0700), not on a TCP port, so no other user can connect.

meshcat's ``listen(port)`` has no address, which serves every interface; this one passes 127.0.0.1.
The page connects to the socket beside it (meshcat's own connects to the host's root, which behind
the Jupyter server's proxy is Jupyter, not meshcat). The server stops once the process that started
it (a notebook kernel) is gone, or on SIGTERM, and removes its folder either way.
"""

from __future__ import annotations

import os
import secrets
import shutil
import signal
import tempfile
import warnings

warnings.filterwarnings("ignore", message="zmq.eventloop.ioloop is deprecated", category=DeprecationWarning)

import tornado.ioloop  # noqa: E402
import tornado.web  # noqa: E402
from meshcat.servers.zmqserver import VIEWER_ROOT, StaticFileHandlerNoCache, WebSocketHandler, ZMQWebSocketBridge  # noqa: E402

HOST = "127.0.0.1"
# The socket is the folder above the page's: ws://127.0.0.1:7000/<secret>/ directly,
# <base_url>proxy/7000/<secret>/ through Jupyter.
PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>tsnvae-lite: the live cell</title>
<style>body { margin: 0; } #meshcat-pane { width: 100vw; height: 100vh; overflow: hidden; }</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script src="main.min.js"></script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
viewer.connect(new URL("..", location.href).href.replace(/^http/, "ws"));
</script>
</body>
</html>
"""


class OwnerOnly(tornado.web.RequestHandler):
    """Answers only a request whose first path segment is the view's secret; any other gets a 404,
    as for a path that is not there, before a page is written or a websocket opened."""

    def prepare(self) -> None:
        given = self.request.path.split("/")[1]
        if not secrets.compare_digest(given.encode(), self.settings["secret"].encode()):
            raise tornado.web.HTTPError(404)


class ViewerPage(OwnerOnly):
    def get(self) -> None:
        self.set_header("Cache-Control", "no-store")
        self.write(PAGE)


class ViewerScript(OwnerOnly, StaticFileHandlerNoCache):
    pass


class SceneSocket(OwnerOnly, WebSocketHandler):
    pass


class OwnerBridge(ZMQWebSocketBridge):
    """meshcat's bridge with its ZeroMQ socket in ``folder`` and its web side under a new secret."""

    def __init__(self, folder: str) -> None:
        self.secret = secrets.token_urlsafe(32)
        super().__init__(zmq_url=f"ipc://{folder}/zmq", host=HOST)
        self.web_url = f"http://{HOST}:{self.fileserver_port}/{self.secret}/static/"

    def make_app(self) -> tornado.web.Application:
        app = tornado.web.Application([
            (r"/[^/]+/static/(?:index\.html)?", ViewerPage),
            (r"/[^/]+/static/(main\.min\.js)", ViewerScript, {"path": VIEWER_ROOT}),
            (r"/[^/]+/", SceneSocket, {"bridge": self}),
        ], secret=self.secret)
        listen = app.listen
        app.listen = lambda port, **kwargs: listen(port, address=HOST, **kwargs)
        return app


def main() -> None:
    parent = os.getppid()
    folder = tempfile.mkdtemp(prefix="tsnvae-view-")  # 0700: no other user can reach the socket inside
    try:
        bridge = OwnerBridge(folder)
        print(f"zmq_url={bridge.zmq_url}")
        print(f"web_url={bridge.web_url}", flush=True)

        def stop_when_orphaned() -> None:
            if os.getppid() != parent:
                bridge.ioloop.stop()

        tornado.ioloop.PeriodicCallback(stop_when_orphaned, 1000).start()
        bridge.ioloop.asyncio_loop.add_signal_handler(signal.SIGTERM, bridge.ioloop.stop)
        bridge.run()
    except KeyboardInterrupt:
        pass
    finally:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
