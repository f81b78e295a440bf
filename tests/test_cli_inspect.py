"""``sb3-jsrl inspect model.zip``: the saved curriculum read as JSON, never unpickled; ``--plot``; ``--version``."""

import base64
import json
import sys
import zipfile

import gymnasium as gym
import pytest
from stable_baselines3 import DQN
from stable_baselines3.common.monitor import Monitor

from sb3_jsrl import CombinationLockGuide, JSRLCallback, __version__
from sb3_jsrl.cli import main

LOCK = {"horizon": 4, "n_actions": 2}


@pytest.fixture(scope="module")
def saved_model(tmp_path_factory):
    """A DQN trained 1200 steps with JSRL on a 4-step lock: an easy curriculum that passes stages."""
    eval_env = Monitor(gym.make("sb3_jsrl/CombinationLock-v0", **LOCK))
    model = DQN(
        "MlpPolicy",
        gym.make("sb3_jsrl/CombinationLock-v0", **LOCK),
        learning_starts=100,
        policy_kwargs={"net_arch": [16]},
        seed=0,
    )
    guide = CombinationLockGuide.from_env(eval_env, epsilon=0.0, seed=0)
    callback = JSRLCallback(guide, eval_env=eval_env, eval_freq=100, n_eval_episodes=2, n_guide_episodes=2, verbose=0)
    model.learn(1200, callback=callback)
    path = tmp_path_factory.mktemp("inspect") / "model.zip"
    model.save(path)
    return path, model.jsrl_state["curriculum"]


def test_inspect_prints_stages_when_passed_and_evaluations(saved_model, capsys):
    path, curriculum = saved_model
    assert main(["inspect", str(path)]) == 0
    out = capsys.readouterr().out
    assert f"{path}: JSRL strategy curriculum, saved at 1200 steps" in out
    horizons, stage, evaluations = curriculum["horizons"], curriculum["stage"], curriculum["evaluations"]
    assert f"stage horizons {horizons}; now stage {stage} (h = {horizons[stage]})" in out
    passed = [e for e in evaluations if e["passed"]]
    assert passed, "the fixture's curriculum should pass a stage"
    for evaluation in passed:
        assert f"stage {evaluation['stage']} (h = {horizons[evaluation['stage']]}) at {evaluation['timestep']}" in out
    assert f"{len(evaluations)} evaluations" in out
    first = evaluations[0]
    assert f"{first['timestep']:>8} {first['stage']:>3} {horizons[first['stage']]:>5} {first['mean_return']:.4g}" in out


def test_inspect_never_unpickles(saved_model, tmp_path, capsys):
    # A zip whose only member is 'data', with a pickled value that would fail if anything unpickled it.
    path, curriculum = saved_model
    with zipfile.ZipFile(path) as archive:
        data = json.loads(archive.read("data"))
    poison = b"cno_such_module\nanything\n."  # pickle's GLOBAL opcode: unpickling imports no_such_module
    data["policy_class"] = {":type:": "<class 'type'>", ":serialized:": base64.b64encode(poison).decode()}
    crafted = tmp_path / "crafted.zip"
    with zipfile.ZipFile(crafted, "w") as archive:
        archive.writestr("data", json.dumps(data))
    assert main(["inspect", str(crafted)]) == 0
    assert f"now stage {curriculum['stage']}" in capsys.readouterr().out


def test_inspect_plot_writes_a_png(saved_model, tmp_path, capsys):
    path, _ = saved_model
    out = tmp_path / "curriculum.png"
    assert main(["inspect", str(path), "--plot", str(out)]) == 0
    assert out.read_bytes().startswith(b"\x89PNG")
    assert f"wrote {out}" in capsys.readouterr().out


def test_inspect_plot_without_matplotlib_names_the_extra(saved_model, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    path, _ = saved_model
    out = tmp_path / "curriculum.png"
    assert main(["inspect", str(path), "--plot", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "matplotlib" in err and 'pip install -e ".[bench]"' in err
    assert not out.exists()


def test_inspect_refuses_models_without_jsrl_state_and_non_models(tmp_path, capsys):
    plain = tmp_path / "plain.zip"
    DQN("MlpPolicy", gym.make("sb3_jsrl/CombinationLock-v0", **LOCK), policy_kwargs={"net_arch": [8]}).save(plain)
    assert main(["inspect", str(plain)]) == 2
    assert "holds no jsrl_state" in capsys.readouterr().err
    text = tmp_path / "notes.zip"
    text.write_text("not a zip")
    assert main(["inspect", str(text)]) == 2
    assert "is not a Stable-Baselines3 model .zip" in capsys.readouterr().err
    assert main(["inspect", str(tmp_path / "missing.zip")]) == 2


def test_version(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out == f"sb3-jsrl {__version__}\n"
