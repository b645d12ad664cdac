import pytest

from tests.conftest import run_kit
from tsnvae_lite import gl


def test_probe_renders_the_red_plate():
    probe = gl.probe_render(size=32, frames=3)
    red, green, blue = probe.mean_rgb
    assert red > 2 * max(green, blue)
    assert probe.backend == "egl"


def test_unknown_backend_names_the_fix(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "vulkan")
    with pytest.raises(gl.RenderError, match="libegl1"):
        gl.choose_backend()


def test_missing_display_backend_fails_with_the_fix():
    # glfw needs a desktop; on a headless machine the doctor must say what to install.
    result = run_kit("doctor", env={"MUJOCO_GL": "glfw", "DISPLAY": "", "WAYLAND_DISPLAY": ""})
    assert result.returncode == 1
    assert "BAD render" in result.stdout
    assert "libegl1 and libgl1-mesa-dri" in result.stdout


def test_a_command_without_gl_says_what_to_install(tmp_path):
    result = run_kit("collect", "--episodes", "1", "--steps", "1", "--quiet", "--out", str(tmp_path / "x.npz"),
                     env={"MUJOCO_GL": "glfw", "DISPLAY": "", "WAYLAND_DISPLAY": ""})
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1].startswith("error: MuJoCo could not")
    assert "libgl1-mesa-dri" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "x.npz").exists()
