"""A missing extra or zoo entry is one line naming what to install or add, never a raw traceback."""

import configparser
import sys
from pathlib import Path

import pytest

from sb3_jsrl.zoo import cli

REPO_ROOT = Path(__file__).resolve().parent.parent


def run_zoo(argv: list[str], capsys) -> tuple[int, str]:
    with pytest.raises(SystemExit) as exit_info:
        cli.main(argv)
    return exit_info.value.code, capsys.readouterr().err


def test_jsrl_zoo_without_rl_zoo3_names_the_extra(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "rl_zoo3", None)
    monkeypatch.setitem(sys.modules, "rl_zoo3.cli", None)
    code, err = run_zoo(["train", "--algo", "dqn_jsrl", "--env", "sb3_jsrl/CombinationLock-v0"], capsys)
    assert code == 2
    assert err.count("\n") == 1
    assert 'pip install -e ".[zoo]"' in err and "sb3-jsrl[zoo]" in err


@pytest.mark.slow  # imports rl_zoo3 (optuna, plotting): seconds, tens of them on a loaded machine
def test_jsrl_zoo_train_on_an_env_without_entry_lists_the_entries(capsys):
    code, err = run_zoo(["train", "--algo", "sac_jsrl", "--env", "Pendulum-v1"], capsys)
    assert code == 2
    assert "no entry for Pendulum-v1" in err
    assert "MountainCarContinuous-v0" in err and "PointMaze_UMaze-v3" in err
    assert "-conf my.yml" in err


@pytest.mark.slow  # imports rl_zoo3 (optuna, plotting): seconds, tens of them on a loaded machine
def test_jsrl_zoo_train_with_own_config_is_checked_too(tmp_path, capsys):
    config = tmp_path / "my.yml"
    config.write_text("Pendulum-v1:\n  n_timesteps: 100\n")
    code, err = run_zoo(["train", "--algo", "sac_jsrl", "--env", "MountainCarContinuous-v0", "-conf", str(config)], capsys)
    assert code == 2
    assert f"{config} has no entry for MountainCarContinuous-v0; it has Pendulum-v1" in err


def test_jsrl_zoo_help_lists_the_entries_per_algorithm(capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["--help"])
    assert exit_info.value.code == 0
    lines = capsys.readouterr().out.splitlines()
    assert "  dqn_jsrl: sb3_jsrl/CombinationLock-v0" in lines
    assert (
        "  sac_jsrl: MountainCarContinuous-v0, sb3_jsrl/KukaGrasp-v0, sb3_jsrl/KukaInstanceGrasp-v0, sb3_jsrl/KukaGrasp-v1, "
        "sb3_jsrl/KukaInstanceGrasp-v1, sb3_jsrl/KukaGrasp-v2, sb3_jsrl/KukaInstanceGrasp-v2, PointMaze_UMaze-v3" in lines
    )


@pytest.mark.slow  # imports rl_zoo3 (optuna, plotting): seconds, tens of them on a loaded machine
def test_jsrl_zoo_enjoy_without_pygame_says_no_render_or_extra(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "pygame", None)
    code, err = run_zoo(["enjoy", "--algo", "dqn_jsrl", "--env", "sb3_jsrl/CombinationLock-v0"], capsys)
    assert code == 2
    assert "pygame" in err and "--no-render" in err and "[zoo]" in err


def install_requires() -> list[str]:
    config = configparser.ConfigParser()
    config.read(REPO_ROOT / "setup.cfg")
    return config["options"]["install_requires"].split()


@pytest.mark.parametrize("package", ["tqdm", "rich", "tensorboard"])
def test_the_core_install_brings_progress_bar_and_tensorboard(package):
    # SB3 raises bare ImportError/AssertionError for progress_bar=True and tensorboard_log= without them.
    assert any(requirement.startswith(package) for requirement in install_requires())


def test_the_zoo_extra_brings_pygame_for_enjoy():
    config = configparser.ConfigParser()
    config.read(REPO_ROOT / "setup.cfg")
    assert "pygame" in config["options.extras_require"]["zoo"]
