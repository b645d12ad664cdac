import pytest

from tsnvae_lite import runmode


@pytest.mark.parametrize("value, expected", [("1", True), ("true", True), ("0", False), ("", False)])
def test_values(monkeypatch, value, expected):
    monkeypatch.setenv(runmode.ENV_VAR, value)
    assert runmode.is_test_mode() is expected
    assert runmode.pick(full=30, test=4) == (4 if expected else 30)


def test_unset_means_full_setting(monkeypatch):
    monkeypatch.delenv(runmode.ENV_VAR, raising=False)
    assert runmode.pick(full="full", test="short") == "full"
    assert "Full setting" in runmode.describe()


def test_unknown_value_names_the_variable_and_the_fix(monkeypatch):
    monkeypatch.setenv(runmode.ENV_VAR, "maybe")
    with pytest.raises(ValueError, match=r"TSNVAE_LITE_TEST='maybe'.*set it to 1"):
        runmode.is_test_mode()
