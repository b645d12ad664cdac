import os
import re
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request

import pytest

from tests.conftest import ROOT


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_lab_serves_on_loopback_with_a_token_at_the_first_notebook(tmp_path):
    port = _free_port()
    log = tmp_path / "lab.log"
    env = {**os.environ, "JUPYTER_RUNTIME_DIR": str(tmp_path), "DISPLAY": ""}
    with open(log, "w") as out:
        lab = subprocess.Popen([sys.executable, "-m", "tsnvae_lite", "lab", "--port", str(port)],
                               stdout=out, stderr=subprocess.STDOUT, cwd=ROOT, env=env)
    try:
        url = None
        for _ in range(120):
            found = re.search(rf"http://127\.0\.0\.1:{port}/lab/tree/notebooks/00_start_here\.ipynb\?token=\w+",
                              log.read_text())
            if found:
                url = found.group(0)
                break
            assert lab.poll() is None, log.read_text()
            time.sleep(0.5)
        assert url, log.read_text()
        with urllib.request.urlopen(url, timeout=30) as page:
            assert page.status == 200
        with pytest.raises(urllib.error.HTTPError, match="403"):  # no token, no access
            urllib.request.urlopen(f"http://127.0.0.1:{port}/api/contents", timeout=30)
    finally:
        lab.terminate()
        lab.wait(timeout=30)
