"""Exact accounting of the five built-in schedules through the real JSRLCallback: DQN, SAC and PPO; Dummy and Subproc;
the visible and the hidden roll-in. In every episode the guide acts in one block from step 0 and never again once
the learner acted, each sub-env draws per episode, the guide-step count is exact, and the state survives save/load."""

import json

import numpy as np
import pytest
from counting_env import FORKED, CountingEnv
from stable_baselines3 import DQN, PPO, SAC
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

from sb3_jsrl import JSRLCallback
from sb3_jsrl.schedules import (
    Curriculum,
    DecayingCap,
    Geometric,
    GuideMeasurement,
    MovingAverageRule,
    RandomHorizons,
    TimeCurriculum,
)

LENGTH = 6
STEPS = 240  # per run, summed over 2 sub-envs
GUIDE_BOX, GUIDE_DISCRETE = 1.75, 2  # a Box action SAC's and PPO's squashed or clipped actions never play exactly


def schedules() -> dict:
    """Fresh schedules (a schedule is a run's state)."""
    return {
        "curriculum": Curriculum(horizons=[3, 1], rule=MovingAverageRule(window=1, threshold=-1.0)),  # passes at once
        "random": RandomHorizons(horizons=[1, 3]),
        "geometric": Geometric(0.5, rollin_prob=0.6, max_horizon=4),
        "decaying_cap": DecayingCap(max_horizon=4),
        "time_curriculum": TimeCurriculum(STEPS // 4, horizons=[3, 1, 0]),
    }


def check_horizons(name: str, per_env: list[list[int]]) -> None:
    """What each schedule must have drawn, per sub-env, episode after episode."""
    every = [k for ks in per_env for k in ks]
    if name in ("curriculum", "time_curriculum"):
        values = {"curriculum": {3, 1}, "time_curriculum": {3, 1, 0}}[name]
        assert set(every) == values
        assert all(ks == sorted(ks, reverse=True) and ks[0] == 3 for ks in per_env)  # stage by stage, never back
    elif name == "random":
        assert set(every) == {1, 3} and all(len(set(ks)) == 2 for ks in per_env)  # per sub-env and per episode
    elif name == "geometric":
        assert set(every) <= set(range(5)) and 0 in every and max(every) >= 2
    else:  # the cap shrinks from H1 = 4 to 0 over the learn
        assert set(every) <= set(range(5)) and max(every) >= 2
        assert all(ks[-1] <= 1 for ks in per_env)
        assert all(np.mean(ks[: len(ks) // 2]) > np.mean(ks[len(ks) // 2 :]) for ks in per_env)


class GuideBlocks(BaseCallback):
    """Visible roll-in: per sub-env and episode, which steps the guide took (from the infos the wrapper writes)."""

    def __init__(self) -> None:
        super().__init__()
        self.episodes: list[list[list[bool]]] = []

    def _on_step(self) -> bool:
        infos, dones = self.locals["infos"], self.locals["dones"]
        if not self.episodes:
            self.episodes = [[[]] for _ in infos]
        for i, info in enumerate(infos):
            self.episodes[i][-1].append(bool(info["guide_acted"]))
            if dones[i]:
                self.episodes[i].append([])
        return True


def block_length(acted: list) -> int:
    """:return: the guide's steps, checked to be one block from step 0"""
    k = next((i for i, a in enumerate(acted) if not a), len(acted))
    assert not any(acted[k:]), f"the guide acted after the learner: {acted}"
    return k


def make_model(algo, vec_env_cls):
    discrete = algo is DQN
    env = make_vec_env(
        CountingEnv,
        n_envs=2,
        seed=0,
        vec_env_cls=vec_env_cls,
        vec_env_kwargs=FORKED if vec_env_cls is SubprocVecEnv else None,
        env_kwargs={"episode_length": LENGTH, "discrete": discrete},
    )
    net = {"net_arch": [8]}
    if algo is PPO:
        return PPO("MlpPolicy", env, n_steps=12, batch_size=24, n_epochs=1, policy_kwargs=net, seed=0)
    return algo("MlpPolicy", env, learning_starts=40, buffer_size=1000, batch_size=8, policy_kwargs=net, seed=0)


def guide_for(algo):
    action = GUIDE_DISCRETE if algo is DQN else GUIDE_BOX

    def guide(observations):
        return np.full((len(observations), *(() if algo is DQN else (1,))), action)

    return guide, action


def run(algo, vec_env_cls, roll_in: str, schedule, steps: int = STEPS, model=None, reset: bool = True):
    model = model or make_model(algo, vec_env_cls)
    guide, _ = guide_for(algo)
    eval_env = Monitor(CountingEnv(LENGTH, discrete=algo is DQN))
    jsrl = JSRLCallback(
        guide, eval_env=eval_env, schedule=schedule, eval_freq=100, n_eval_episodes=2, n_guide_episodes=2, roll_in=roll_in
    )
    blocks = GuideBlocks()
    model.learn(steps, callback=CallbackList([jsrl, blocks]), reset_num_timesteps=reset)
    return model, jsrl, blocks


def hidden_blocks(model, action) -> list[list[int]]:
    """Hidden roll-in: the guide's block per sub-env and episode, read from the actions each sub-env received."""
    per_env = model.get_env().get_attr("episode_actions")
    return [[block_length([a == [action] for a in episode]) for episode in episodes if episode] for episodes in per_env]


COMBINATIONS = [
    (DQN, DummyVecEnv, "visible"),
    (SAC, SubprocVecEnv, "visible"),
    (SAC, DummyVecEnv, "hidden"),
    (PPO, DummyVecEnv, "hidden"),
    (PPO, SubprocVecEnv, "hidden"),
]


@pytest.mark.parametrize("algo, vec_env_cls, roll_in", COMBINATIONS, ids=lambda x: getattr(x, "__name__", x))
@pytest.mark.parametrize("name", list(schedules()))
def test_each_schedule_accounts_exactly(name, algo, vec_env_cls, roll_in):
    model, _, blocks = run(algo, vec_env_cls, roll_in, schedules()[name])
    _, action = guide_for(algo)
    if roll_in == "visible":
        per_env = [[block_length(episode) for episode in episodes if episode] for episodes in blocks.episodes]
        assert model.jsrl_state["guide_steps"] == sum(sum(episode) for episodes in blocks.episodes for episode in episodes)
        # The replay buffer holds what was executed: the next observation carries the action the env received.
        buffer = model.replay_buffer
        stored = buffer.actions[: buffer.pos].reshape(-1)
        executed = buffer.next_observations[: buffer.pos].reshape(-1, 2)[:, 1]
        np.testing.assert_allclose(stored * (1 if algo is DQN else 2.0), executed, atol=1e-5)
    else:
        assert not any(any(episode) for episodes in blocks.episodes for episode in episodes)  # the learner sees none
        per_env = hidden_blocks(model, action)
        assert model.jsrl_state["guide_steps"] == sum(map(sum, per_env))
    check_horizons(name, per_env)
    assert model.jsrl_state["strategy"] == name and model.jsrl_state["schedule"]["name"] == name


@pytest.mark.parametrize("name", list(schedules()))
def test_each_schedules_state_round_trips_and_resumes_after_save_and_load(name, tmp_path):
    model, _, _ = run(SAC, DummyVecEnv, "visible", schedules()[name], steps=STEPS // 2)
    state = model.jsrl_state
    fresh = schedules()[name]
    fresh.load_state_dict(json.loads(json.dumps(state["schedule"])))
    assert fresh.state_dict() == state["schedule"] or name == "time_curriculum"  # its stage follows the run's clock
    model.save(tmp_path / "model.zip")
    loaded = SAC.load(tmp_path / "model.zip", env=make_model(SAC, DummyVecEnv).get_env())
    assert loaded.jsrl_state == json.loads(json.dumps(state))
    resumed, _, blocks = run(SAC, DummyVecEnv, "visible", schedules()[name], model=loaded, reset=False)
    after = resumed.jsrl_state
    assert after["curriculum"]["evaluations"][: len(state["curriculum"]["evaluations"])] == state["curriculum"]["evaluations"]
    assert after["guide_steps"] == state["guide_steps"] + sum(map(sum, (e for es in blocks.episodes for e in es)))
    assert after["curriculum"]["stage"] >= state["curriculum"]["stage"]
    if name == "time_curriculum":  # the stage follows the run's environment steps, the first learn's included
        assert after["curriculum"]["stage"] == min(resumed.num_timesteps // (STEPS // 4), 2)


def test_schedule_with_conflicting_options_is_refused():
    with pytest.raises(ValueError, match=r"schedule=Geometric\(...\) is given together with \['horizons', 'window'\]"):
        JSRLCallback(lambda obs: obs, schedule=Geometric(0.5), horizons=[1], window=3)
    with pytest.raises(TypeError, match="schedule must be a Schedule"):
        JSRLCallback(lambda obs: obs, schedule="curriculum")  # type: ignore[arg-type]


def test_the_shorthands_build_the_schedules_they_name():
    assert isinstance(JSRLCallback(lambda obs: obs).schedule.rule, type(Curriculum().rule))  # the default rule
    paper = JSRLCallback(lambda obs: obs, window=5, tolerance=0.0).schedule
    assert isinstance(paper, Curriculum) and isinstance(paper.rule, MovingAverageRule)
    assert (paper.rule.window, paper.rule.tolerance, paper.rule.per_stage_window) == (5, 0.0, False)
    assert isinstance(JSRLCallback(lambda obs: obs, strategy="random").schedule, RandomHorizons)
    with pytest.raises(ValueError, match="strategy='random' judges no stage"):
        JSRLCallback(lambda obs: obs, strategy="random", window=3)
    with pytest.warns(DeprecationWarning, match="n_guide_episodes"):
        assert JSRLCallback(lambda obs: obs, n_horizon_episodes=7).n_guide_episodes == 7


def test_one_callback_serves_an_off_policy_and_then_an_on_policy_run():
    guide, _ = guide_for(SAC)
    callback = JSRLCallback(guide, eval_env=Monitor(CountingEnv(LENGTH)), horizons=[2], eval_freq=10**6, verbose=0)
    make_model(SAC, DummyVecEnv).learn(20, callback=callback)
    assert callback.roll_in is None  # the constructor's None, not the first run's "visible"
    ppo = make_model(PPO, DummyVecEnv)
    ppo.learn(24, callback=callback)
    assert ppo.jsrl_state["roll_in"] == "hidden"


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: Geometric(1.0), r"continue_prob must be a probability in \[0, 1\)"),
        (lambda: Geometric(0.5, rollin_prob=-0.1), r"rollin_prob must be a probability in \[0, 1\]"),
        (lambda: TimeCurriculum(0, horizons=[1, 0]), "steps_per_stage must be a positive whole number"),
        (lambda: DecayingCap(cap=1.5), r"cap must be a probability"),
        (lambda: RandomHorizons(horizons=[]), "at least one stage"),
    ],
)
def test_bad_schedule_parameters_are_refused(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_geometric_draws_have_the_stated_distribution():
    schedule = Geometric(0.75, rollin_prob=0.8)
    draws = schedule.episode_horizons(200_000, np.random.default_rng(0))
    assert np.mean(draws == 0) == pytest.approx(0.2, abs=0.005)
    assert draws.mean() == pytest.approx(0.8 / (1 - 0.75), rel=0.02)
    assert Geometric(0.75, max_horizon=3).episode_horizons(1000, np.random.default_rng(0)).max() == 3


def test_schedules_that_follow_a_run_say_so_without_one():
    for schedule in (DecayingCap(max_horizon=4), TimeCurriculum(10, horizons=[1, 0])):
        schedule.start(GuideMeasurement.nothing(), None)
        with pytest.raises(RuntimeError, match="through JSRLCallback"):
            schedule.episode_horizons(1, np.random.default_rng(0))
