"""The meshcat mirror, the static page, the loopback server (the cell's browser check: test_viz_browser.py)."""

import asyncio
import base64
import json
import os
import stat
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path
from urllib.parse import urlsplit

import numpy as np
import psutil
import pytest
import tornado.httpclient
import tornado.websocket

import tsnvae_lite  # noqa: F401  (chooses the GL backend)
from tsnvae_lite.gl import mujoco
from tsnvae_lite.viz import mirror, window

# isort: split
import meshcat  # noqa: E402

XML = """<mujoco><worldbody>
  <geom name="floor" type="plane" size="0.5 0.5 0.01" rgba="0.8 0.8 0.8 1"/>
  <geom name="red" type="box" pos="0.2 0 0.05" size="0.05 0.04 0.03" rgba="1 0 0 1"/>
  <body name="arm" pos="0 0.2 0.1" euler="30 0 0">
    <joint type="hinge" axis="0 0 1"/>
    <geom name="green" type="capsule" size="0.03 0.05" rgba="0 1 0 1"/>
    <geom name="blue" type="cylinder" pos="0.1 0 0" size="0.04 0.05" rgba="0 0 1 1"/>
    <geom name="hidden" type="sphere" size="0.01" rgba="1 1 1 0"/>
    <geom name="collision" type="sphere" size="0.01" group="3"/>
  </body>
</worldbody></mujoco>"""


@pytest.fixture
def scene():
    model = mujoco.MjModel.from_xml_string(XML)
    data = mujoco.MjData(model)
    data.qpos[0] = 0.7
    mujoco.mj_forward(model, data)
    recorder = window.Recorder()
    return model, data, recorder, meshcat.Visualizer(window=recorder)


def test_every_visible_geom_is_mirrored_in_its_colour(scene):
    model, data, recorder, vis = scene
    view = mirror.Mirror(vis, model)
    assert [v.path for v in view.views] == ["cell/floor", "cell/red", "cell/green", "cell/blue"]
    red = recorder.tree.child(["meshcat", "cell", "red"]).object
    assert red is not None and b"Box" in red


def test_poses_follow_mujoco_and_cylinders_turn_from_y_to_z(scene):
    model, data, _, vis = scene
    view = mirror.Mirror(vis, model)
    poses = view.poses(data)
    blue = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "blue")
    pose = poses["cell/blue"]
    assert np.allclose(pose[:3, 3], data.geom_xpos[blue])
    # meshcat draws a cylinder along its y axis; after the offset that axis is the geom's z axis
    assert np.allclose(pose[:3, 1], data.geom_xmat[blue].reshape(3, 3)[:, 2])


def test_capsule_mesh_spans_its_length(scene):
    shape = mirror._capsule_mesh(radius=0.03, half_length=0.05)
    z = shape.vertices[:, 2]
    assert np.isclose(z.max(), 0.08) and np.isclose(z.min(), -0.08)
    assert np.allclose(np.hypot(*shape.vertices[:, :2].T).max(), 0.03)


def test_static_page_needs_no_server_and_holds_the_scene(scene):
    model, data, recorder, vis = scene
    mirror.Mirror(vis, model).update(data)
    page = recorder.html()
    assert recorder.live is None
    assert "new MeshCat.Viewer" in page
    assert len(recorder.commands()) == 8  # 4 objects and their 4 poses
    assert all(base64.b64encode(c).decode() in page for c in recorder.commands())
    vis["cell/red"].delete()
    assert len(recorder.commands()) == 6


def test_blocking_calls_refuse_instead_of_hanging(scene):
    *_, vis = scene
    with pytest.raises(RuntimeError, match="static_html"):
        vis.wait()
    with pytest.raises(RuntimeError, match="blocks"):
        vis.get_image()


def test_projection_puts_the_target_at_the_centre():
    pixel = mirror.project(np.array([0.1, 0.2, 0.3]), target=[0.1, 0.2, 0.3], eye=[1, 0, 1], fov_deg=40,
                           width=800, height=600)
    assert np.allclose(pixel, [[400, 300]])
    above = mirror.project(np.array([0.1, 0.2, 0.4]), [0.1, 0.2, 0.3], [1, 0, 1], 40, 800, 600)
    assert above[0, 1] < 300  # higher in the world is higher in the picture


def _listening(pid: int) -> list[str]:
    return [c.laddr.ip for c in psutil.Process(pid).net_connections() if c.status == psutil.CONN_LISTEN]


def test_live_server_listens_on_loopback_only_and_stops():
    live = window.start_server()
    process = live.server_proc
    try:
        addresses = _listening(process.pid)
        assert addresses and set(addresses) == {"127.0.0.1"}
        assert live.web_url.startswith("http://127.0.0.1:")
    finally:
        window.stop_server(live)
    assert process.poll() is not None


def _socket_folder(live) -> Path:
    return Path(live.zmq_url.removeprefix("ipc://")).parent


def test_zmq_listens_in_a_folder_only_its_user_enters_and_the_folder_goes_with_the_server():
    live = window.start_server()
    folder = _socket_folder(live)
    try:
        assert live.zmq_url.startswith("ipc://")  # no TCP port for ZeroMQ at all
        info = folder.stat()
        assert info.st_uid == os.getuid() and stat.S_IMODE(info.st_mode) == 0o700
        assert len(_listening(live.server_proc.pid)) == 1  # the web port only
    finally:
        window.stop_server(live)
    assert not folder.exists()


def test_server_stops_when_its_kernel_dies():
    code = ("import os, tsnvae_lite.viz.window as w; s = w.start_server(); "
            "print(s.server_proc.pid, s.zmq_url, flush=True); os._exit(0)")  # like a killed kernel: no atexit
    child = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    pid, zmq_url = child.stdout.split()[-2:]
    for _ in range(50):
        if not psutil.pid_exists(int(pid)) or psutil.Process(int(pid)).status() == psutil.STATUS_ZOMBIE:
            break
        time.sleep(0.1)
    else:
        psutil.Process(int(pid)).kill()
        pytest.fail("the meshcat server outlived the process that started it")
    assert not Path(zmq_url.removeprefix("ipc://")).parent.exists()


def test_importing_the_viewer_raises_no_deprecation_warning():
    result = subprocess.run([sys.executable, "-W", "error::DeprecationWarning", "-c",
                             "import tsnvae_lite.viz, tsnvae_lite.viz.server"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_live_view_embeds_the_loopback_server_and_closes_it(scene):
    from tsnvae_lite.viz import CellView

    model, data, *_ = scene
    view = CellView(model, data, live=True)
    process = view.window.live.server_proc
    frame = view.show()
    assert frame.src.startswith("http://127.0.0.1:") and frame.src == view.window.web_url
    view.update(data)  # reaches the live server and the recorder alike
    assert "new MeshCat.Viewer" in view.html()
    view.close()
    assert process.poll() is not None and view.window.live is None


def test_the_live_page_connects_to_the_socket_beside_it_so_a_proxy_can_carry_both():
    import urllib.request

    live = window.start_server()
    try:
        page = urllib.request.urlopen(live.web_url, timeout=30).read().decode()
        assert 'new URL("..", location.href)' in page and 'src="main.min.js"' in page
        script = urllib.request.urlopen(live.web_url + "main.min.js", timeout=30).read()
        assert b"MeshCat" in script
    finally:
        window.stop_server(live)


@pytest.fixture
def live_view(scene):
    from tsnvae_lite.viz import CellView

    model, data, *_ = scene
    view = CellView(model, data, live=True)
    yield view
    view.close()


def _websocket(url: str, count: int) -> list[bytes]:
    """The first ``count`` messages that a websocket client at ``url`` receives."""
    async def receive() -> list[bytes]:
        connection = await tornado.websocket.websocket_connect(url)
        try:
            return [await asyncio.wait_for(connection.read_message(), 30) for _ in range(count)]
        finally:
            connection.close()

    return asyncio.run(receive())


def _without_secret(web_url: str) -> list[str]:
    """Paths another local client could try: meshcat's own, and the view's with a wrong secret."""
    parts = urlsplit(web_url)
    secret = parts.path.split("/")[1]
    wrong = ("A" if secret[0] != "A" else "B") + secret[1:]
    return [f"http://{parts.netloc}{path}" for path in
            ("/", "/static/", "/static/index.html", "/static/main.min.js", f"/{wrong}/", f"/{wrong}/static/",
             f"/{wrong}/static/main.min.js", f"/{secret}x/static/", f"/{secret[:-1]}/static/")]


def test_the_owner_with_the_secret_gets_the_whole_scene(live_view):
    url = live_view.window.web_url
    assert urllib.request.urlopen(url, timeout=30).status == 200
    expected = live_view.window.commands()
    received = _websocket(url.removesuffix("static/").replace("http", "ws", 1), len(expected))  # as the page does
    assert sorted(received) == sorted(expected)


def test_a_websocket_without_the_views_secret_is_refused_before_any_scene(live_view):
    for url in _without_secret(live_view.window.web_url):
        with pytest.raises(tornado.httpclient.HTTPClientError) as refused:
            _websocket(url.replace("http", "ws", 1), 1)
        assert refused.value.code == 404, url


def test_the_viewer_page_and_script_without_the_views_secret_are_refused(live_view):
    for url in _without_secret(live_view.window.web_url):
        with pytest.raises(urllib.error.HTTPError) as refused:
            urllib.request.urlopen(url, timeout=30)
        assert refused.value.code == 404 and b"MeshCat" not in refused.value.read(), url


# Runs as root, imports while still root, then becomes the user nobody: from there on, another local user.
PROBE = """
import json, os, socket, sys
import umsgpack, zmq
path, ports = sys.argv[1], sys.argv[2:]
os.setgroups([]); os.setgid(65534); os.setuid(65534)
result = {"uid": os.getuid()}
try:
    with socket.socket(socket.AF_UNIX) as raw:
        raw.connect(path)
    result["connect"] = "connected"
except OSError as err:
    result["connect"] = type(err).__name__
context = zmq.Context()
for url in [f"ipc://{path}"] + [f"tcp://127.0.0.1:{p}" for p in ports]:
    for frames in ([b"get_scene"], [b"delete", b"/meshcat", umsgpack.packb({"type": "delete", "path": "/meshcat"})]):
        request = context.socket(zmq.REQ)
        request.setsockopt(zmq.LINGER, 0)
        request.connect(url)
        request.send_multipart(frames)
        result[f"{url} {frames[0].decode()}"] = request.recv().decode()[:40] if request.poll(1000) else None
        request.close()
print(json.dumps(result))
"""


@pytest.mark.skipif(os.geteuid() != 0, reason="acting as another local user needs root (CI runs as root)")
def test_another_local_user_can_neither_read_nor_delete_the_scene_over_zmq(live_view):
    live = live_view.window.live
    before = live.get_scene()
    ports = [str(c.laddr.port) for c in psutil.Process(live.server_proc.pid).net_connections()
             if c.status == psutil.CONN_LISTEN]
    probe = subprocess.run([sys.executable, "-c", PROBE, live.zmq_url.removeprefix("ipc://"), *ports],
                           capture_output=True, text=True, timeout=120)
    assert probe.returncode == 0, probe.stderr
    result = json.loads(probe.stdout)
    assert result.pop("uid") == 65534 and result.pop("connect") == "PermissionError"
    assert len(result) == 2 * (1 + len(ports)) and all(reply is None for reply in result.values()), result
    after = live.get_scene()  # the owner's own ZeroMQ client still reaches it, and nothing was deleted
    assert after == before and all(base64.b64encode(c).decode() in after for c in live_view.window.commands())


@pytest.fixture
def jupyter_server(monkeypatch, tmp_path):
    """This process posing as a kernel started by a Jupyter server at /user/ana/ (its runtime file)."""
    import json
    import os

    info = {"pid": os.getpid(), "url": "http://127.0.0.1:1/user/ana/", "base_url": "/user/ana/"}
    (tmp_path / f"jpserver-{os.getpid()}.json").write_text(json.dumps(info))
    monkeypatch.setenv("JUPYTER_RUNTIME_DIR", str(tmp_path))
    monkeypatch.setenv("JPY_PARENT_PID", str(os.getpid()))
    return info


def test_in_jupyterlab_the_live_view_loads_through_the_jupyter_servers_proxy(jupyter_server, monkeypatch):
    from tsnvae_lite.viz import jupyter

    assert jupyter.kernel_server()["base_url"] == "/user/ana/"
    monkeypatch.setattr(jupyter, "has_proxy", lambda server: True)
    assert jupyter.browser_url("http://127.0.0.1:7003/SECRET/static/") == "/user/ana/proxy/7003/SECRET/static/"


def test_without_the_proxy_the_live_view_keeps_meshcats_address_and_says_why(jupyter_server, monkeypatch, capsys):
    from tsnvae_lite.viz import jupyter

    monkeypatch.setattr(jupyter, "has_proxy", lambda server: False)
    assert jupyter.browser_url("http://127.0.0.1:7003/static/") == "http://127.0.0.1:7003/static/"
    assert "Install it into that server's environment" in capsys.readouterr().err


def test_a_script_or_nbmake_kernel_keeps_meshcats_address(monkeypatch):
    from tsnvae_lite.viz import jupyter

    monkeypatch.delenv("JPY_PARENT_PID", raising=False)
    assert jupyter.kernel_server() is None
    assert jupyter.browser_url("http://127.0.0.1:7003/static/") == "http://127.0.0.1:7003/static/"
