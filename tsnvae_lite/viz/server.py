"""`python -m tsnvae_lite.viz.server`: meshcat's bridge, listening on 127.0.0.1 only.

meshcat 0.3.2 binds its ZeroMQ socket to 127.0.0.1 but calls tornado's ``listen(port)`` without an
address, which serves the viewer on every interface. This subclass passes the address. The
server also stops by itself once the process that started it (a notebook kernel) is gone, so a
killed kernel leaves no server behind.
"""

from __future__ import annotations

import os
import warnings

warnings.filterwarnings("ignore", message="zmq.eventloop.ioloop is deprecated", category=DeprecationWarning)

import tornado.ioloop  # noqa: E402
from meshcat.servers.zmqserver import ZMQWebSocketBridge  # noqa: E402

HOST = "127.0.0.1"


class LoopbackBridge(ZMQWebSocketBridge):
    def make_app(self):
        app = super().make_app()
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
