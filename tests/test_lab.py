import json
import os
import re
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from tests.conftest import ROOT


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _first_answer(url: str, lab: subprocess.Popen, log):
    """Jupyter prints its URL before its loop binds the port: a refused connection means "not yet" while it runs."""
    for _ in range(60):
        try:
            return urllib.request.urlopen(url, timeout=30)
        except urllib.error.URLError as error:
            if not isinstance(error.reason, ConnectionRefusedError) or lab.poll() is not None:
                raise AssertionError(log.read_text()) from error
            time.sleep(0.5)
    raise AssertionError(f"nothing listened at {url} for 30 s:\n{log.read_text()}")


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
        with _first_answer(url, lab, log) as page:
            assert page.status == 200
        with pytest.raises(urllib.error.HTTPError, match="403"):  # no token, no access
            urllib.request.urlopen(f"http://127.0.0.1:{port}/api/contents", timeout=30)
    finally:
        lab.terminate()
        lab.wait(timeout=30)


def test_the_class_image_installs_what_ci_installs_and_copies_the_kit_where_its_kernels_import_it():
    dockerfile = (ROOT / "hub" / "Dockerfile").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    ci_packages = set(re.search(r"--no-install-recommends \\\n(.*?)>", ci, re.S).group(1).split())
    image_packages = set(re.search(r"--no-install-recommends (.*?)\\", dockerfile).group(1).split())
    tests_and_grading = {"chromium", "bubblewrap"}  # the browser tests; `grade`, which a lecturer runs, not the class
    assert ci_packages - tests_and_grading <= image_packages, ci_packages - image_packages
    assert "-r environment.txt" in dockerfile and "--out /opt/handout" in dockerfile
    home = re.search(r"ENV HOME=(\S+) PYTHONPATH=(\S+)", dockerfile)
    start = (ROOT / "hub" / "start.sh").read_text()
    assert home.group(2) == home.group(1) + "/tsnvae-lite" and 'copy="$HOME/tsnvae-lite"' in start
    # the image's handout unless the hub names one
    assert 'cp -r "${TSNVAE_LITE_HANDOUT:-/opt/handout}" "$copy"' in start
    assert os.access(ROOT / "hub" / "start.sh", os.X_OK)


def test_a_students_lab_turns_off_the_instructor_tools_that_the_lecturers_keeps():
    from tsnvae_lite.viz import jupyter

    setting = f"--LabApp.app_settings_dir={jupyter.STUDENT_SETTINGS}"
    assert setting in jupyter.lab_command(8888, ROOT) and setting not in jupyter.lab_command(8888, ROOT, lecturer=True)
    disabled = json.loads((jupyter.STUDENT_SETTINGS / "page_config.json").read_text())["disabledExtensions"]
    overrides = json.loads((jupyter.STUDENT_SETTINGS / "overrides.json").read_text())
    news = overrides["@jupyterlab/apputils-extension:notification"]
    assert news["fetchNews"] == "false"
    bundle = Path(sys.prefix, "share", "jupyter", "labextensions", "@jupyter", "nbgrader", "static")
    plugins = set(re.findall(r'"(@jupyter/nbgrader:[\w-]+)"', "".join(p.read_text() for p in bundle.glob("*.js"))))
    assert set(disabled) <= plugins and plugins - set(disabled) == {"@jupyter/nbgrader:validate-assignment"}, plugins
