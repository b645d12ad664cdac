import pytest

from tests.conftest import run_kit
from tsnvae_lite import cli


def _commands() -> list[str]:
    sub = next(a for a in cli.parser()._actions if a.dest == "command")
    return sorted(sub.choices)


@pytest.mark.parametrize("command", _commands())
def test_every_command_has_help(command, capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main([command, "--help"])
    assert exit_.value.code == 0
    assert command in capsys.readouterr().out


def test_doctor_passes_here():
    result = run_kit("doctor")
    assert result.returncode == 0, result.stdout + result.stderr
    for line in ("ok  torch device:", "ok  render: MUJOCO_GL=egl", "All checks passed."):
        assert line in result.stdout
