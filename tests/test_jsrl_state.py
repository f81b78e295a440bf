"""``model.jsrl_state``: sb3-jsrl 0.1's records load and resume; records edited into nonsense are refused, in ``learn``
and in ``sb3-jsrl inspect``."""

import copy
import json
import math
import zipfile

import gymnasium as gym
import pytest
from stable_baselines3 import DQN
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.monitor import Monitor

from sb3_jsrl import CombinationLockGuide, JSRLCallback
from sb3_jsrl.cli import main
from sb3_jsrl.common.jsrl_state import check_jsrl_state
from sb3_jsrl.schedules import Curriculum, MovingAverageRule, RandomHorizons

LOCK = {"horizon": 6, "n_actions": 3}

# What sb3-jsrl 0.1 saved after 600 steps: stage 1 of [6, 3, 0], passed at 300 with a window of 2.
STATE_0_1 = {
    "strategy": "curriculum",
    "curriculum": {
        "horizons": [6, 3, 0],
        "window": 2,
        "tolerance": 0.05,
        "threshold": None,
        "stage": 1,
        "best_moving_average": 0.9,
        "evaluations": [
            {"timestep": 200, "stage": 0, "mean_return": 0.8},
            {"timestep": 300, "stage": 0, "mean_return": 1.0},
            {"timestep": 400, "stage": 1, "mean_return": 0.4},
        ],
    },
    "roll_in": "visible",
    "guide_steps": 1234,
}
RANDOM_0_1 = {
    "strategy": "random",
    "curriculum": {**STATE_0_1["curriculum"], "stage": 0, "best_moving_average": None},  # type: ignore[dict-item]
    "roll_in": "visible",
    "guide_steps": 10,
}


def lock_env():
    return Monitor(gym.make("sb3_jsrl/CombinationLock-v0", **LOCK))


def saved_model(tmp_path, state: dict, steps: int = 600):
    """A DQN of ``steps`` timesteps carrying ``state``, saved and loaded again."""
    model = DQN("MlpPolicy", make_vec_env("sb3_jsrl/CombinationLock-v0", env_kwargs=LOCK), policy_kwargs={"net_arch": [8]})
    model.num_timesteps = steps
    model.jsrl_state = copy.deepcopy(state)  # type: ignore[attr-defined]
    model.save(tmp_path / "model.zip")
    return DQN.load(tmp_path / "model.zip", env=make_vec_env("sb3_jsrl/CombinationLock-v0", env_kwargs=LOCK))


def test_a_0_1_curriculum_resumes_with_the_per_stage_window_rule_and_its_best(tmp_path):
    model = saved_model(tmp_path, STATE_0_1)
    guide = CombinationLockGuide.from_env(lock_env())
    callback = JSRLCallback(guide, eval_env=lock_env(), eval_freq=100, n_eval_episodes=2, verbose=0)
    model.learn(100, callback=callback, reset_num_timesteps=False)
    schedule = callback.schedule
    assert isinstance(schedule, Curriculum) and schedule.horizons == [6, 3, 0]
    rule = schedule.rule
    assert isinstance(rule, MovingAverageRule) and rule.per_stage_window and rule.window == 2
    state = model.jsrl_state
    # Its best carried over, and stage 1's window went on from its one 0.1 evaluation.
    assert state["schedule"]["rule"]["best"] >= 0.9 and state["guide_steps"] >= 1234
    evaluations = state["curriculum"]["evaluations"]
    assert [e["timestep"] for e in evaluations] == [200, 300, 400, 700]
    assert evaluations[-1]["stage"] == 1 and evaluations[-1]["horizon"] == 3
    assert not math.isnan(evaluations[-1]["statistic"])  # a full window: 0.4 and this evaluation's return


def test_a_0_1_random_run_resumes_as_random_horizons(tmp_path):
    model = saved_model(tmp_path, RANDOM_0_1)
    callback = JSRLCallback(
        CombinationLockGuide.from_env(lock_env()), eval_env=lock_env(), strategy="random", eval_freq=10**6, verbose=0
    )
    model.learn(50, callback=callback, reset_num_timesteps=False)
    assert isinstance(callback.schedule, RandomHorizons) and callback.schedule.horizons == [6, 3, 0]
    assert model.jsrl_state["schedule"] == {"name": "random", "horizons": [6, 3, 0], "stage": 0}


def tampered(state: dict, path: tuple, value=None, delete: bool = False) -> dict:
    state = copy.deepcopy(state)
    parent = state
    for key in path[:-1]:
        parent = parent[key]
    if delete:
        del parent[path[-1]]
    else:
        parent[path[-1]] = value
    return state


TAMPERED = {
    "nan best (0.1)": (STATE_0_1, ("curriculum", "best_moving_average"), math.nan, "best_moving_average must be a finite"),
    "infinite best (0.1)": (STATE_0_1, ("curriculum", "best_moving_average"), math.inf, "best_moving_average must be a"),
    "no stage": (STATE_0_1, ("curriculum", "stage"), None, "has no 'stage'"),
    "no curriculum": (STATE_0_1, ("curriculum",), None, "has no 'curriculum'"),
    "fractional stage": (STATE_0_1, ("curriculum", "stage"), 1.5, "saved stage must be a non-negative whole number"),
    "stage outside": (STATE_0_1, ("curriculum", "stage"), 3, "stage 3 is outside the saved horizons"),
    "huge horizons": (STATE_0_1, ("curriculum", "horizons"), [2**62 + 1, 3, 0], "at most 2\\*\\*62"),
    "nan evaluation": (STATE_0_1, ("curriculum", "evaluations", 0, "mean_return"), math.nan, "mean_return must be a finite"),
    "unknown strategy": (STATE_0_1, ("strategy",), "greedy", "none of sb3-jsrl's schedules"),
}


def current_state() -> dict:
    """A record in today's form (with its "schedule")."""
    return check_jsrl_state(STATE_0_1)


@pytest.mark.parametrize("name", sorted(TAMPERED))
def test_a_tampered_state_is_refused_in_learn_and_in_inspect(name, tmp_path, capsys):
    state, path, value, message = TAMPERED[name]
    bad = tampered(state, path, value, delete=value is None)
    with pytest.raises(ValueError, match=message):
        check_jsrl_state(bad)
    model = saved_model(tmp_path, bad)
    callback = JSRLCallback(CombinationLockGuide.from_env(lock_env()), eval_env=lock_env(), eval_freq=10**6, verbose=0)
    with pytest.raises(ValueError, match=message):
        model.learn(10, callback=callback, reset_num_timesteps=False)
    assert main(["inspect", str(tmp_path / "model.zip")]) == 2
    assert "model.zip" in capsys.readouterr().err


@pytest.mark.parametrize("best", [math.nan, math.inf])
def test_a_non_finite_best_in_todays_form_is_refused(best, tmp_path):
    bad = tampered(current_state(), ("schedule", "rule", "best"), best)
    with pytest.raises(ValueError, match="best"):
        check_jsrl_state(bad)
    with zipfile.ZipFile(tmp_path / "x.zip", "w") as archive:
        archive.writestr("data", json.dumps({"jsrl_state": bad}))
    assert main(["inspect", str(tmp_path / "x.zip")]) == 2


def test_a_schedule_that_is_not_the_strategy_is_refused():
    bad = tampered(current_state(), ("schedule", "name"), "random")
    with pytest.raises(ValueError, match="The saved schedule 'random' is not the saved strategy 'curriculum'"):
        check_jsrl_state(bad)
