"""JSRLCallback in SB3's style: parametrised over DQN, QR-DQN, SAC and TD3 with tiny networks. After learn() ends in
any way the user's env behaves as before; the guide acts only on steps the callback stores; bad set-ups are refused."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from counting_env import FORKED, ConstantGuide, CountingEnv
from sb3_contrib import QRDQN
from stable_baselines3 import DQN, SAC, TD3
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv

from sb3_jsrl import EnvMethodGuide, JSRLCallback, JSRLVecEnvWrapper, find_jsrl_wrapper
from sb3_jsrl.schedules import Curriculum, MovingAverageRule

# Runs here that end before the callback's first evaluation do so on purpose: they test the roll-in, not the
# curriculum (tests/test_callback_reliability.py checks the warning itself).

ALGOS = [DQN, QRDQN, SAC, TD3]
EPISODE = 5


def is_discrete(algo) -> bool:
    return algo in (DQN, QRDQN)


def make_model(algo, env=None, **kwargs):
    discrete = is_discrete(algo)
    env = env if env is not None else make_vec_env(CountingEnv, env_kwargs={"discrete": discrete, "episode_length": EPISODE})
    net_arch = {"net_arch": [8], "n_quantiles": 5} if algo is QRDQN else {"net_arch": [8]}
    return algo("MlpPolicy", env, learning_starts=10, buffer_size=500, batch_size=8, policy_kwargs=net_arch, seed=0, **kwargs)


def guide_for(algo) -> ConstantGuide:
    return ConstantGuide(2, discrete=True) if is_discrete(algo) else ConstantGuide(1.0)


def jsrl(algo, **kwargs) -> JSRLCallback:
    own_horizons = "schedule" in kwargs or "max_horizon" in kwargs
    options = {"eval_freq": 10_000, "verbose": 0, **({} if own_horizons else {"horizons": [3]}), **kwargs}
    return JSRLCallback(guide_for(algo), eval_env=CountingEnv(discrete=is_discrete(algo), episode_length=EPISODE), **options)


def stored_and_executed(model) -> tuple[np.ndarray, np.ndarray]:
    """The stored actions, in the env's units, and the actions the env received (carried by the next observation)."""
    buffer = model.replay_buffer
    n = buffer.buffer_size if buffer.full else buffer.pos
    stored = buffer.actions[:n].reshape(-1)
    executed = buffer.next_observations[:n].reshape(-1, 2)[:, 1]
    return (stored * 2.0 if isinstance(model.action_space, gym.spaces.Box) else stored), executed


class RaiseAt(BaseCallback):
    """Raises KeyboardInterrupt at a given step, after the callbacks before it in a CallbackList ran."""

    def __init__(self, step: int, hook: str = "step") -> None:
        super().__init__()
        self.step, self.hook = step, hook

    def _on_step(self) -> bool:
        if self.hook == "step" and self.num_timesteps >= self.step:
            raise KeyboardInterrupt
        return True

    def _on_rollout_end(self) -> None:
        if self.hook == "rollout_end" and self.num_timesteps >= self.step:
            raise KeyboardInterrupt


@pytest.mark.parametrize("algo", ALGOS, ids=lambda a: a.__name__)
@pytest.mark.parametrize("hook", ["step", "rollout_end"])
@pytest.mark.parametrize("reset_num_timesteps", [True, False])
def test_after_learn_ends_with_an_exception_the_buffer_holds_only_executed_actions(algo, hook, reset_num_timesteps):
    model = make_model(algo)
    with pytest.raises(KeyboardInterrupt):
        model.learn(200, callback=CallbackList([jsrl(algo), RaiseAt(23, hook)]))
    # A plain learn() afterwards: the guide never acts unseen, so every stored action is the executed one.
    model.learn(60, reset_num_timesteps=reset_num_timesteps)
    stored, executed = stored_and_executed(model)
    np.testing.assert_allclose(stored, executed, atol=1e-5)
    # And a new JSRLCallback takes over the env as if nothing had happened.
    callback = jsrl(algo)
    model.learn(40, callback=callback, reset_num_timesteps=False)
    stored, executed = stored_and_executed(model)
    np.testing.assert_allclose(stored, executed, atol=1e-5)
    assert model.jsrl_state["guide_steps"] > 0 and find_jsrl_wrapper(model.get_env()) is None


class GuideStepsPerEpisode(BaseCallback):
    """Counts, per sub-env and episode, the steps the guide took (read from the infos the wrapper writes)."""

    def __init__(self) -> None:
        super().__init__()
        self.episodes: list[int] = []
        self._current: list[int] | None = None

    def _on_step(self) -> bool:
        infos, dones = self.locals["infos"], self.locals["dones"]
        if self._current is None:
            self._current = [0] * len(infos)
        for i, info in enumerate(infos):
            self._current[i] += int(info["guide_acted"])
            if dones[i]:
                self.episodes.append(self._current[i])
                self._current[i] = 0
        return True


@pytest.mark.parametrize("algo", ALGOS, ids=lambda a: a.__name__)
def test_every_episode_is_jump_started_also_the_first_ones_of_a_resumed_run(algo, tmp_path):
    model = make_model(algo, env=make_vec_env(CountingEnv, n_envs=2, env_kwargs={"discrete": is_discrete(algo)}))
    counter = GuideStepsPerEpisode()
    model.learn(40, callback=CallbackList([jsrl(algo), counter]))
    assert counter.episodes and set(counter.episodes) == {3}
    model.save(tmp_path / "model.zip")
    loaded = algo.load(
        tmp_path / "model.zip", env=make_vec_env(CountingEnv, n_envs=2, env_kwargs={"discrete": is_discrete(algo)})
    )
    counter = GuideStepsPerEpisode()
    loaded.learn(40, callback=CallbackList([jsrl(algo), counter]), reset_num_timesteps=False)
    assert len(counter.episodes) >= 4 and set(counter.episodes) == {3}


@pytest.mark.parametrize("algo", ALGOS, ids=lambda a: a.__name__)
def test_the_gym_env_given_to_the_model_is_refused_as_eval_env(algo):
    env = CountingEnv(discrete=is_discrete(algo))
    model = make_model(algo, env=env)
    with pytest.raises(ValueError, match="eval_env is the training env"):
        model.learn(10, callback=JSRLCallback(guide_for(algo), eval_env=env, horizons=[1]))
    assert find_jsrl_wrapper(model.get_env()) is None


def test_an_eval_env_with_other_spaces_is_refused_at_set_up():
    model = make_model(SAC)
    for other in (CountingEnv(discrete=True), CountingEnv(obs_type="image")):
        with pytest.raises(ValueError, match=r"The evaluation env has .*_space .*, but the training env has"):
            model.learn(10, callback=JSRLCallback(ConstantGuide(1.0), eval_env=other, horizons=[1]))


def test_an_env_id_is_accepted_as_eval_env():
    model = SAC("MlpPolicy", "Pendulum-v1", learning_starts=10, buffer_size=100, policy_kwargs={"net_arch": [8]})
    callback = JSRLCallback(lambda obs: np.zeros((len(obs), 1), np.float32), eval_env="Pendulum-v1", n_guide_episodes=1)
    model.learn(20, callback=callback)
    assert callback.curriculum.horizons[0] == 180  # H1: the guide's episodes on the eval env last 200 steps


def test_nan_guide_actions_are_refused_before_anything_is_stored():
    model = make_model(SAC)
    nan_guide = lambda obs: np.full((len(obs), 1), np.nan, np.float32)  # noqa: E731
    with pytest.raises(ValueError, match=r"The guide <function .*> returned actions that are not finite"):
        model.learn(20, callback=JSRLCallback(nan_guide, eval_env=CountingEnv(), horizons=[3], eval_freq=10_000))
    assert model.replay_buffer.size() == 0


def test_an_env_method_guide_whose_method_the_sub_envs_lack_is_refused_when_the_wrapper_is_built():
    venv = make_vec_env(CountingEnv, n_envs=2, vec_env_cls=SubprocVecEnv, vec_env_kwargs=FORKED)
    try:
        with pytest.raises(ValueError, match=r"calls each sub-env's expert_action\(\), but the sub-envs .* have no such"):
            JSRLVecEnvWrapper(venv, EnvMethodGuide("expert_action"))
    finally:
        venv.close()


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"threshold": math.nan}, "threshold must be a finite return"),
        ({"threshold": "high"}, "threshold must be a finite return"),
        ({"horizons": [np.int64(3), True]}, "horizons must be non-negative whole numbers"),
        ({"horizons": "30"}, "horizons must be a sequence"),
        ({"max_horizon": 2.5}, "max_horizon must be a positive whole number of steps"),
    ],
)
def test_bad_options_are_refused_naming_what_was_expected(kwargs, message):
    with pytest.raises(ValueError, match=message):
        JSRLCallback(ConstantGuide(1.0), **kwargs)


def test_numpy_integers_are_accepted_as_horizons_everywhere():
    callback = JSRLCallback(ConstantGuide(1.0), horizons=[np.int64(3), np.int32(0)], max_horizon=None)
    assert callback.horizons == [3, 0] and all(type(h) is int for h in callback.horizons)
    assert JSRLCallback(ConstantGuide(1.0), max_horizon=np.int64(6)).max_horizon == 6
    wrapper = JSRLVecEnvWrapper(make_vec_env(CountingEnv), ConstantGuide(1.0))
    wrapper.horizon = np.int64(3)
    assert wrapper.horizon == 3


def test_horizon_is_the_deprecated_name_of_max_horizon():
    with pytest.warns(DeprecationWarning, match="max_horizon"):
        callback = JSRLCallback(ConstantGuide(1.0), horizon=8)
    assert callback.max_horizon == 8
    with pytest.warns(DeprecationWarning), pytest.raises(ValueError, match="max_horizon only"):
        JSRLCallback(ConstantGuide(1.0), max_horizon=4, horizon=4)


def test_the_default_output_shows_the_plan_the_numbers_that_decide_each_stage_and_the_outcome(capsys):
    model = make_model(DQN)
    eval_env = CountingEnv(discrete=True, episode_length=EPISODE)
    callback = JSRLCallback(ConstantGuide(2, discrete=True), eval_env=eval_env, horizons=[3, 0], eval_freq=20, window=2)
    model.learn(80, callback=callback)
    lines = capsys.readouterr().out.splitlines()
    jsrl_lines = [line for line in lines if line.startswith("JSRL")]
    assert jsrl_lines[0].startswith(
        "JSRL: the guide alone returns 0 (95% interval 0 to 0, 100 episodes) in 5.0 steps; stage horizons [3, 0]; "
        "a stage passes when moving average of the last 2 evaluations"
    )
    assert jsrl_lines[0].endswith("; the last stage (h = 0) from step 20 at the earliest (1 evaluation of 4)")
    assert jsrl_lines[1] == "JSRL 20 steps: stage 0 (h = 3) returns 0; not decided yet (target 0)"
    assert jsrl_lines[2] == "JSRL 40 steps: stage 0 (h = 3) returns 0; statistic 0 vs target 0 -> stage 1 (h = 0)"
    assert jsrl_lines[-1] == "JSRL done at 80 steps: stage 1 of 1 (h = 0); passed: stage 0 at 40"


def test_the_plan_warns_when_a_learn_ends_before_its_curriculum_can_reach_the_last_stage(capsys):
    # Three stages before h = 0, each judged on a full window of 3 of its own evaluations, every 10 steps: step 90.
    rule = MovingAverageRule(window=3, per_stage_window=True)
    callback = jsrl(DQN, schedule=Curriculum(horizons=[3, 2, 1, 0], rule=rule), eval_freq=10, verbose=1)
    with pytest.warns(UserWarning, match=r"the last stage \(h = 0\) NOT reachable in this learn\(\)"):
        make_model(DQN).learn(60, callback=callback)
    plan = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("JSRL: "))
    assert plan.endswith(
        "; the last stage (h = 0) NOT reachable in this learn(): it needs 9 evaluations at the least, one every 10 "
        "steps, so step 90, after this learn() ends at 60 (6 evaluations)"
    )
    # Within reach, the plan says from when, and nothing is warned about.
    callback = jsrl(DQN, schedule=Curriculum(horizons=[3, 2, 1, 0], rule=rule), eval_freq=10, verbose=1)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        make_model(DQN).learn(100, callback=callback)
    assert not [w for w in caught if "JSRLCallback" in str(w.message)]
    plan = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("JSRL: "))
    assert plan.endswith("; the last stage (h = 0) from step 90 at the earliest (9 evaluations of 10)")


def test_the_plan_says_which_stages_rounding_to_the_same_horizon_were_merged(capsys):
    model = make_model(DQN)
    model.learn(20, callback=jsrl(DQN, max_horizon=9, eval_freq=10, verbose=1))
    plan = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("JSRL: "))
    assert "stage horizons [8, 7, 6, 5, 4, 3, 2, 1, 0] (10 stages of H1 = 9 round to 9 distinct horizons" in plan
    assert "the stages at h = 4 are merged" in plan
    assert model.jsrl_state["curriculum"]["horizons"] == [8, 7, 6, 5, 4, 3, 2, 1, 0]


def test_an_eval_freq_beyond_the_budget_is_warned_about():
    model = make_model(DQN)
    with pytest.warns(UserWarning, match="evaluates first at 10000 steps, after this learn"):
        model.learn(30, callback=jsrl(DQN))


def test_random_strategy_draws_each_episodes_horizon_from_the_stage_horizons():
    model = make_model(DQN, env=make_vec_env(CountingEnv, n_envs=2, env_kwargs={"discrete": True, "episode_length": 8}))
    counter = GuideStepsPerEpisode()
    model.learn(400, callback=CallbackList([jsrl(DQN, strategy="random", horizons=[6, 3, 0]), counter]))
    assert set(counter.episodes) == {6, 3, 0}


class GuidedStepIndices(BaseCallback):
    """The step index within its episode (CountingEnv's observation) of every step the guide took."""

    def __init__(self) -> None:
        super().__init__()
        self.indices: list[int] = []

    def _on_step(self) -> bool:
        observations = self.locals["new_obs"]
        for i, info in enumerate(self.locals["infos"]):
            if info["guide_acted"]:
                # The observation after the step; at an episode's end the terminal one.
                t = info["terminal_observation"][0] if self.locals["dones"][i] else observations[i][0]
                self.indices.append(int(t) - 1)
        return True


@pytest.mark.parametrize("algo", [DQN, SAC], ids=lambda a: a.__name__)
def test_a_continued_learn_never_jump_starts_episodes_mid_way(algo):
    model = make_model(algo, env=make_vec_env(CountingEnv, n_envs=2, env_kwargs={"discrete": is_discrete(algo)}))
    model.learn(12, callback=jsrl(algo))  # 6 steps of each sub-env's 5-step episodes: the next ones are under way
    recorder = GuidedStepIndices()
    model.learn(40, callback=CallbackList([jsrl(algo), recorder]), reset_num_timesteps=False)
    assert recorder.indices and set(recorder.indices) == {0, 1, 2}  # h = 3: steps 0-2 of an episode, never later
