import csv
import json
import warnings
import zipfile

import gymnasium as gym
import numpy as np
import pytest
from counting_env import ConstantGuide, CountingEnv
from stable_baselines3 import DQN, PPO, SAC
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize, VecTransposeImage

from sb3_jsrl import CombinationLockGuide, JSRLCallback, JSRLVecEnvWrapper, find_jsrl_wrapper

LOCK = {"horizon": 6, "n_actions": 3}


class StepCountingEnv(CountingEnv):
    """Counts every step and reset it receives, to prove evaluation never touches the training env."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.n_steps = 0
        self.n_resets = 0

    def reset(self, *, seed=None, options=None):
        self.n_resets += 1
        return super().reset(seed=seed, options=options)

    def step(self, action):
        self.n_steps += 1
        return super().step(action)


def lock_env():
    return Monitor(gym.make("sb3_jsrl/CombinationLock-v0", **LOCK))


def dqn(env, **kwargs):
    settings = {"learning_starts": 50, "buffer_size": 1000, "policy_kwargs": {"net_arch": [16]}, "seed": 0}
    return DQN("MlpPolicy", env, **{**settings, **kwargs})


def test_evaluation_never_steps_or_resets_the_training_env():
    train_env = DummyVecEnv([lambda: Monitor(StepCountingEnv(episode_length=5))])
    eval_env = Monitor(StepCountingEnv(episode_length=5))
    model = SAC("MlpPolicy", train_env, learning_starts=10, buffer_size=500, policy_kwargs={"net_arch": [8]})
    callback = JSRLCallback(
        ConstantGuide(1.0), eval_env=eval_env, horizons=[3, 0], eval_freq=20, n_eval_episodes=2, n_guide_episodes=3
    )
    model.learn(100, callback=callback)
    inner = train_env.envs[0].unwrapped
    assert inner.n_steps == 100
    # learn()'s reset (whose episodes the inserted wrapper jump-starts), then one reset per finished episode.
    assert inner.n_resets == 1 + 100 // 5
    # The guide alone for 3 episodes, then 5 evaluations of 2 episodes, all on the eval env.
    assert eval_env.unwrapped.n_steps == 5 * 3 + 5 * 2 * 5
    assert len(model.jsrl_state["curriculum"]["evaluations"]) == 5


def test_one_line_use_wraps_beneath_vec_transpose_image_and_unwraps_after_training():
    env = make_vec_env(CountingEnv, env_kwargs={"discrete": True, "obs_type": "image"})
    seen = []

    def guide(obs):
        seen.append(obs.shape)
        return np.zeros(len(obs), dtype=np.int64)

    model = DQN("CnnPolicy", env, learning_starts=10, buffer_size=100, policy_kwargs={"net_arch": [8]})
    assert isinstance(model.env, VecTransposeImage)
    callback = JSRLCallback(guide, eval_env=CountingEnv(discrete=True, obs_type="image"), horizons=[2], eval_freq=10_000)
    model.learn(20, callback=callback)
    assert seen and set(seen) == {(1, 36, 36, 3)}  # the raw, channel-last observations
    assert isinstance(model.env, VecTransposeImage) and find_jsrl_wrapper(model.env) is None
    callback.on_training_end()  # rl_zoo3 may call it twice
    assert find_jsrl_wrapper(model.env) is None


def test_explicitly_wrapped_envs_with_vec_normalize_work_and_the_guide_comes_from_the_wrapper():
    guide = ConstantGuide(1.0)
    env = VecNormalize(JSRLVecEnvWrapper(make_vec_env(CountingEnv), guide))
    eval_env = VecNormalize(JSRLVecEnvWrapper(make_vec_env(CountingEnv), guide), training=False, norm_reward=False)
    model = SAC("MlpPolicy", env, learning_starts=10, buffer_size=500, policy_kwargs={"net_arch": [8]})
    model.learn(60, callback=JSRLCallback(eval_env=eval_env, horizons=[2, 0], eval_freq=20, n_eval_episodes=2))
    assert find_jsrl_wrapper(model.env) is env.venv and guide.calls > 0
    np.testing.assert_allclose(eval_env.obs_rms.mean, env.obs_rms.mean)


def test_vec_normalize_without_our_wrapper_is_refused_with_instructions():
    model = SAC("MlpPolicy", VecNormalize(make_vec_env(CountingEnv)), buffer_size=100, policy_kwargs={"net_arch": [8]})
    with pytest.raises(ValueError, match=r"VecNormalize.*Wrap both envs explicitly.*JSRLVecEnvWrapper"):
        model.learn(10, callback=JSRLCallback(ConstantGuide(1.0), eval_env=CountingEnv(), horizons=[1]))


def test_on_policy_algorithms_are_refused_a_visible_roll_in():
    model = PPO("MlpPolicy", make_vec_env(CountingEnv), n_steps=16, batch_size=16)
    callback = JSRLCallback(ConstantGuide(1.0), eval_env=CountingEnv(), horizons=[1], roll_in="visible")
    with pytest.raises(ValueError, match=r"PPO is on-policy.*roll_in='hidden'"):
        model.learn(16, callback=callback)


class CustomLoopDQN(DQN):
    """An algorithm whose own rollout loop does not expose `buffer_actions` to callbacks."""

    def collect_rollouts(
        self, env, callback, train_freq, replay_buffer, action_noise=None, learning_starts=0, log_interval=None
    ):
        actions, _ = self._sample_action(learning_starts, action_noise, env.num_envs)
        _, _, _, infos = env.step(actions)
        callback.update_locals({"infos": infos})
        callback.on_step()
        raise AssertionError("JSRLCallback should have refused to go on")


def test_a_rollout_loop_without_buffer_actions_is_refused():
    model = CustomLoopDQN("MlpPolicy", make_vec_env(CountingEnv, env_kwargs={"discrete": True}), buffer_size=100)
    callback = JSRLCallback(ConstantGuide(0, discrete=True), eval_env=CountingEnv(discrete=True), horizons=[1])
    with pytest.raises(RuntimeError, match="does not expose `buffer_actions`"):
        model.learn(10, callback=callback)


@pytest.mark.parametrize(
    "kwargs, error, message",
    [
        ({"strategy": "greedy"}, ValueError, "strategy must be one of"),
        ({"max_horizon": 10, "horizons": [5, 0]}, ValueError, "not both"),
        ({"max_horizon": 0}, ValueError, "max_horizon must be a positive"),
        ({"eval_freq": 0}, ValueError, "eval_freq must be a positive"),
        ({"window": 0}, ValueError, "window must be"),
        ({"tolerance": -0.1}, ValueError, "tolerance must be"),
        ({"offline_fraction": 1.0}, ValueError, "offline_fraction"),
        ({"best_from_guide": 1}, TypeError, "best_from_guide must be True or False"),
    ],
)
def test_bad_arguments_are_refused_at_construction(kwargs, error, message):
    with pytest.raises(error, match=message):
        JSRLCallback(ConstantGuide(1.0), **kwargs)


def test_missing_guide_and_missing_horizon_are_explained():
    model = dqn(make_vec_env("sb3_jsrl/CombinationLock-v0", env_kwargs=LOCK))
    with pytest.raises(ValueError, match="needs a guide"):
        model.learn(10, callback=JSRLCallback(eval_env=lock_env()))
    guide = CombinationLockGuide.from_env(lock_env())
    with pytest.raises(ValueError, match=r"give max_horizon=\.\.\. or horizons=\.\.\."), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model.learn(10, callback=JSRLCallback(guide))


def test_a_guide_given_to_both_the_wrapper_and_the_callback_is_refused():
    env = JSRLVecEnvWrapper(make_vec_env(CountingEnv), ConstantGuide(1.0))
    model = SAC("MlpPolicy", env, buffer_size=100, policy_kwargs={"net_arch": [8]})
    with pytest.raises(ValueError, match="not both"):
        model.learn(10, callback=JSRLCallback(ConstantGuide(0.5), eval_env=CountingEnv(), horizons=[1]))


def test_the_guides_horizon_is_measured_on_the_eval_env():
    model = dqn(make_vec_env("sb3_jsrl/CombinationLock-v0", env_kwargs=LOCK))
    eval_env = lock_env()
    callback = JSRLCallback(CombinationLockGuide.from_env(eval_env), eval_env=eval_env, n_stages=3, n_guide_episodes=5)
    model.learn(10, callback=callback)
    assert model.jsrl_state["curriculum"]["horizons"] == [4, 2, 0]


def test_without_eval_env_training_returns_are_judged_with_one_warning(tmp_path):
    model = dqn(make_vec_env("sb3_jsrl/CombinationLock-v0", env_kwargs=LOCK))
    guide = CombinationLockGuide.from_env(lock_env())
    with pytest.warns(UserWarning, match="no eval_env") as record:
        model.learn(200, callback=JSRLCallback(guide, horizons=[6, 0], eval_freq=30, window=1))
    assert sum("no eval_env" in str(w.message) for w in record) == 1
    evaluations = model.jsrl_state["curriculum"]["evaluations"]
    # The perfect guide opens every lock at h = 6: the first stage passes on training returns alone.
    assert evaluations[0]["mean_return"] == 1.0 and model.jsrl_state["curriculum"]["stage"] == 1


def test_jsrl_metrics_are_logged_with_progress_bar_and_tensorboard(tmp_path):
    model = dqn(make_vec_env("sb3_jsrl/CombinationLock-v0", env_kwargs=LOCK), tensorboard_log=str(tmp_path / "tb"))
    model.set_logger(configure(str(tmp_path / "log"), ["csv", "tensorboard"]))
    guide = CombinationLockGuide.from_env(lock_env())
    callback = JSRLCallback(guide, eval_env=lock_env(), horizons=[6, 0], eval_freq=100, window=1)
    model.learn(300, callback=callback, progress_bar=True)
    rows = list(csv.DictReader((tmp_path / "log" / "progress.csv").open()))
    expected = {"jsrl/horizon", "jsrl/stage", "jsrl/guide_fraction", "jsrl/eval_mean", "jsrl/statistic", "jsrl/target"}
    assert expected <= set(rows[0])
    judged = [row for row in rows if row["jsrl/eval_mean"]]
    # The statistic logged is the judged stage's moving average (with window=1, that evaluation's return).
    assert judged and all(float(row["jsrl/statistic"]) == float(row["jsrl/eval_mean"]) for row in judged)
    assert list((tmp_path / "log").glob("events.out.tfevents.*"))


def test_curriculum_survives_save_and_load_and_resumes_without_pickling_the_guide(tmp_path):
    eval_env = lock_env()
    guide = CombinationLockGuide.from_env(eval_env)
    model = dqn(make_vec_env("sb3_jsrl/CombinationLock-v0", env_kwargs=LOCK))
    # A perfect guide at h = 6 passes the first stage after one evaluation.
    model.learn(100, callback=JSRLCallback(guide, eval_env=eval_env, horizons=[6, 3, 0], eval_freq=50, window=1))
    state = model.jsrl_state
    assert state["curriculum"]["stage"] >= 1
    model.save(tmp_path / "model.zip")
    with zipfile.ZipFile(tmp_path / "model.zip") as archive:
        data = archive.read("data").decode()
    assert "CombinationLockGuide" not in data and "JSRLVecEnvWrapper" not in data
    assert json.loads(data)["jsrl_state"] == state

    loaded = DQN.load(tmp_path / "model.zip", env=make_vec_env("sb3_jsrl/CombinationLock-v0", env_kwargs=LOCK))
    assert loaded.jsrl_state == state
    # The saved curriculum resumes; different horizons given to the new callback are reported, not used.
    callback = JSRLCallback(guide, eval_env=eval_env, horizons=[6, 5, 4, 3, 0], eval_freq=10_000)
    with pytest.warns(UserWarning, match=r"Resuming the model's curriculum with horizons \[6, 3, 0\]"):
        loaded.learn(20, callback=callback, reset_num_timesteps=False)
    assert callback.curriculum.stage == state["curriculum"]["stage"]
    assert callback.curriculum.horizons == [6, 3, 0]
    assert callback.train_wrapper.horizon == [6, 3, 0][state["curriculum"]["stage"]]


@pytest.mark.parametrize("best_from_guide, stage", [(True, 0), (False, 1)])
def test_the_first_stage_must_match_the_guide_unless_the_best_starts_from_the_pair(best_from_guide, stage):
    eval_env = lock_env()
    env = make_vec_env("sb3_jsrl/CombinationLock-v0", env_kwargs=LOCK)
    # No update before the last step: the learner stays untrained, so the pair (guide for 2 steps) fails the lock.
    model = dqn(env, learning_starts=1000)
    callback = JSRLCallback(
        CombinationLockGuide.from_env(eval_env),
        eval_env=eval_env,
        horizons=[2, 0],
        eval_freq=50,
        n_eval_episodes=5,
        window=2,
        best_from_guide=best_from_guide,
    )
    model.learn(100, callback=callback)
    curriculum = model.jsrl_state["curriculum"]
    assert [e["mean_return"] for e in curriculum["evaluations"]] == [0.0, 0.0]
    assert callback.guide_measurement.mean_return == 1.0
    assert curriculum["stage"] == stage


def test_a_new_run_starts_a_new_curriculum():
    eval_env = lock_env()
    guide = CombinationLockGuide.from_env(eval_env)
    model = dqn(make_vec_env("sb3_jsrl/CombinationLock-v0", env_kwargs=LOCK))
    model.learn(100, callback=JSRLCallback(guide, eval_env=eval_env, horizons=[6, 3, 0], eval_freq=50, window=1))
    callback = JSRLCallback(guide, eval_env=eval_env, horizons=[6, 0], eval_freq=10_000)
    model.learn(10, callback=callback)
    assert callback.curriculum.stage == 0 and model.jsrl_state["curriculum"]["horizons"] == [6, 0]


def test_the_training_env_is_refused_as_eval_env():
    env = make_vec_env(CountingEnv)
    model = SAC("MlpPolicy", env, buffer_size=100, policy_kwargs={"net_arch": [8]})
    for eval_env in (env, env.envs[0]):
        with pytest.raises(ValueError, match="eval_env is the training env"):
            model.learn(10, callback=JSRLCallback(ConstantGuide(1.0), eval_env=eval_env, horizons=[1]))
        assert find_jsrl_wrapper(model.env) is None  # a refused set-up leaves the env as it was


def test_an_eval_env_is_judged_with_each_runs_own_guide_and_left_as_it_was_given():
    inner = DummyVecEnv([lambda: Monitor(CountingEnv(discrete=True))])
    eval_env = VecMonitor(inner)
    first, second = ConstantGuide(0, discrete=True), ConstantGuide(2, discrete=True)
    for guide in (first, second):
        model = dqn(make_vec_env(CountingEnv, env_kwargs={"discrete": True}), learning_starts=10)
        callback = JSRLCallback(guide, eval_env=eval_env, horizons=[2], eval_freq=20, n_guide_episodes=2, verbose=0)
        calls_of_first = first.calls
        model.learn(60, callback=callback)
        assert eval_env.venv is inner and find_jsrl_wrapper(eval_env) is None
    assert first.calls == calls_of_first  # the second run never called the first run's guide
    assert second.calls > 0


def test_an_eval_env_that_is_no_env_is_refused_naming_what_was_expected():
    with pytest.raises(TypeError, match="eval_env must be a gymnasium Env, a VecEnv or a gymnasium env id, got list"):
        JSRLCallback(ConstantGuide(1.0), eval_env=[1, 2])  # type: ignore[arg-type]
