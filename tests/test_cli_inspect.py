"""``sb3-jsrl inspect model.zip``: the saved curriculum read as JSON, never unpickled; ``--plot``; ``--version``."""

import base64
import json
import math
import sys
import zipfile

import gymnasium as gym
import pytest
from stable_baselines3 import DQN
from stable_baselines3.common.monitor import Monitor

from sb3_jsrl import CombinationLockGuide, JSRLCallback, __version__
from sb3_jsrl.cli import curriculum_trace, main, plot_curriculum
from sb3_jsrl.common.jsrl_state import check_jsrl_state, passed_stages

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
    return path, model.jsrl_state


def test_inspect_prints_stages_when_passed_and_evaluations(saved_model, capsys):
    path, state = saved_model
    curriculum = state["curriculum"]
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
    path, state = saved_model
    with zipfile.ZipFile(path) as archive:
        data = json.loads(archive.read("data"))
    poison = b"cno_such_module\nanything\n."  # pickle's GLOBAL opcode: unpickling imports no_such_module
    data["policy_class"] = {":type:": "<class 'type'>", ":serialized:": base64.b64encode(poison).decode()}
    crafted = tmp_path / "crafted.zip"
    with zipfile.ZipFile(crafted, "w") as archive:
        archive.writestr("data", json.dumps(data))
    assert main(["inspect", str(crafted)]) == 0
    assert f"now stage {state['curriculum']['stage']}" in capsys.readouterr().out


def test_inspect_plot_writes_a_png(saved_model, tmp_path, capsys):
    path, _ = saved_model
    out = tmp_path / "curriculum.png"
    assert main(["inspect", str(path), "--plot", str(out)]) == 0
    assert out.read_bytes().startswith(b"\x89PNG")
    assert f"wrote {out}" in capsys.readouterr().out


def test_the_plotted_trace_drops_h_at_the_passing_evaluation(saved_model):
    _, state = saved_model
    curriculum = state["curriculum"]
    trace = curriculum_trace(state)
    assert [point.timestep for point in trace] == [e["timestep"] for e in curriculum["evaluations"]]
    passed = [point for point in trace if point.passed]
    assert passed and [(point.stage, point.timestep) for point in passed] == passed_stages(curriculum)
    for point in passed:  # the drop is drawn at the evaluation that passed the stage, not at the next one
        assert point.horizon_after == curriculum["horizons"][point.stage + 1]
    assert trace[-1].horizon_after == curriculum["horizons"][curriculum["stage"]]


# sb3-jsrl 0.1 saved no statistics, targets nor guide return: a record of two passing evaluations, then one at stage 1.
STATE_0_1 = {
    "strategy": "curriculum",
    "roll_in": "visible",
    "guide_steps": 10,
    "curriculum": {
        "horizons": [2, 1, 0],
        "window": 2,
        "tolerance": 0.05,
        "threshold": None,
        "stage": 1,
        "best_moving_average": 1.0,
        "evaluations": [
            {"timestep": 100, "stage": 0, "mean_return": 1.0},
            {"timestep": 200, "stage": 0, "mean_return": 1.0},
            {"timestep": 300, "stage": 1, "mean_return": 0.0},
        ],
    },
}


def test_a_0_1_record_is_judged_again_by_its_rule_with_the_best_from_the_guide():
    trace = curriculum_trace(check_jsrl_state(STATE_0_1))
    assert [point.passed for point in trace] == [False, True, False]
    assert math.isnan(trace[0].statistic) and math.isnan(trace[0].target)  # no best yet: 0.1 saved no guide return
    assert (trace[1].statistic, trace[1].target, trace[1].horizon_after) == (1.0, pytest.approx(0.95), 1)
    with_guide = check_jsrl_state({**STATE_0_1, "guide_measurement": {"mean_return": 1.0}})
    assert curriculum_trace(with_guide)[0].target == pytest.approx(0.95)


def test_the_plotted_trace_takes_saved_statistics_and_targets_as_they_are():
    evaluation = {"timestep": 10, "stage": 0, "mean_return": 0.5, "horizon": 2, "statistic": 0.7, "target": 0.6}
    saved = {"horizons": [2, 1, 0], "stage": 1, "evaluations": [{**evaluation, "passed": True}]}
    (point,) = curriculum_trace({"curriculum": saved})
    assert (point.statistic, point.target, point.passed, point.horizon_after) == (0.7, 0.6, True, 1)


def test_the_plot_says_what_its_lines_are(saved_model, tmp_path):
    labels = plot_curriculum({**STATE_0_1, "guide_measurement": {"mean_return": 1.0}}, str(tmp_path / "c.png"), title="t")
    assert "target: best moving average - 5% of |best|" in labels
    assert "(the first best is the guide's return)" in labels
    assert {"guide horizon h", "a stage passed here", "evaluation mean return"} <= set(labels)
    _, state = saved_model  # the default rule: its evidence against its pass bound, in a panel of their own
    labels = plot_curriculum(state, str(tmp_path / "d.png"), title="t")
    assert "the test's log-likelihood ratio" in labels
    assert any(label.startswith("target: the sequential test's pass bound (error rates alpha") for label in labels)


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
