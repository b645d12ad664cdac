"""`python -m tsnvae_lite.viz.server`: meshcat's bridge, listening on 127.0.0.1 only.

meshcat 0.3.2 binds its ZeroMQ socket to 127.0.0.1 but calls tornado's ``listen(port)`` without an
address, which serves the viewer on every interface. This subclass passes the address. Its viewer
page connects to the socket beside the page (meshcat's own connects to the host's root, which behind
the Jupyter server's proxy is Jupyter, not meshcat). The server also stops by itself once the
process that started it (a notebook kernel) is gone, so a killed kernel leaves no server behind.
"""

from __future__ import annotations

import os
import warnings

warnings.filterwarnings("ignore", message="zmq.eventloop.ioloop is deprecated", category=DeprecationWarning)

import tornado.ioloop  # noqa: E402
import tornado.web  # noqa: E402
from meshcat.servers.zmqserver import ZMQWebSocketBridge  # noqa: E402

HOST = "127.0.0.1"
# The socket is the folder above the page's: ws://127.0.0.1:7000/ directly, <base_url>proxy/7000/ through Jupyter.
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


class ViewerPage(tornado.web.RequestHandler):
    def get(self) -> None:
        self.set_header("Cache-Control", "no-store")
        self.write(PAGE)


class LoopbackBridge(ZMQWebSocketBridge):
    def make_app(self):
        app = super().make_app()
        app.add_handlers(r".*", [(r"/static/(?:index\.html)?", ViewerPage)])  # before meshcat's own routes
        listen = app.listen
        app.listen = lambda port, **kwargs: listen(port, address=HOST, **kwargs)
        return app


def main() -> None:
    parent = os.getppid()
    bridge = LoopbackBridge(host=HOST)
    print(f"zmq_url={bridge.zmq_url}")
    print(f"web_url={bridge.web_url}", flush=True)

    def stop_when_orphaned() -> None:
        if os.getppid() != parent:
            bridge.ioloop.stop()

    tornado.ioloop.PeriodicCallback(stop_when_orphaned, 1000).start()
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
