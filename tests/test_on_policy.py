"""JSRL for on-policy learners: the hidden roll-in keeps every guide step out of the rollout buffer."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from counting_env import FORKED, ConstantGuide, CountingEnv, MaskedCountingEnv
from sb3_contrib import MaskablePPO, RecurrentPPO
from stable_baselines3 import A2C, DQN, PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.logger import configure
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

from sb3_jsrl import CombinationLockGuide, JSRLCallback, JSRLVecEnvWrapper
from sb3_jsrl.common import GuideAdapter
from sb3_jsrl.common.roll_in import HiddenRollIn

GUIDE_ACTION = 1.75  # a Box action the learner's clipped Gaussian never plays exactly
H = 2
LENGTH = 6


class BufferRecorder(BaseCallback):
    """Keeps a copy of every rollout buffer, with the learner's log-probabilities of the stored actions."""

    def __init__(self, check_log_probs: bool = True) -> None:
        super().__init__()
        self.check_log_probs = check_log_probs
        self.rollouts: list[dict] = []

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        buffer = self.model.rollout_buffer
        rollout = {
            "observations": (
                {k: v.copy() for k, v in buffer.observations.items()}
                if isinstance(buffer.observations, dict)
                else buffer.observations.copy()
            ),
            "episode_starts": buffer.episode_starts.copy().astype(bool),
            "actions": buffer.actions.copy(),
            "log_probs": buffer.log_probs.copy(),
        }
        if self.check_log_probs:
            # The policy has not been trained on this rollout yet: it must give the stored actions the stored log-probs.
            data = next(buffer.get(batch_size=None))
            actions = (
                data.actions.long().flatten() if isinstance(self.model.action_space, gym.spaces.Discrete) else data.actions
            )
            with th.no_grad():
                _, log_prob, _ = self.model.policy.evaluate_actions(data.observations, actions)
            rollout["learner_log_probs"] = log_prob.numpy()
            rollout["stored_log_probs"] = data.old_log_prob.numpy()
        self.rollouts.append(rollout)


def step_index(observations: dict | np.ndarray) -> np.ndarray:
    """:return: the step index t of every stored observation, shape (n_steps, n_envs)"""
    vector = observations["vector"] if isinstance(observations, dict) else observations
    return vector[..., 0]


def callback(guide, env_kwargs: dict | None = None, eval_env: gym.Env | None = None, **kwargs) -> JSRLCallback:
    """A JSRL callback that keeps one horizon (no evaluation changes the stage during these short runs)."""
    kwargs = {"horizons": [H], "eval_freq": 10**6, "n_guide_episodes": 1, **kwargs}
    return JSRLCallback(guide, eval_env=Monitor(eval_env or CountingEnv(LENGTH, **(env_kwargs or {}))), **kwargs)


def check_buffer(recorder: BufferRecorder, horizon: int) -> None:
    """Only learner steps, from index h on; each episode's first learner step, and only it, has episode_start."""
    assert recorder.rollouts
    assert recorder.rollouts[0]["episode_starts"][0].all()
    for rollout in recorder.rollouts:
        t = step_index(rollout["observations"])
        assert (t >= horizon).all(), np.unique(t)
        np.testing.assert_array_equal(rollout["episode_starts"], t == horizon)
        if "learner_log_probs" in rollout:
            np.testing.assert_allclose(rollout["learner_log_probs"], rollout["stored_log_probs"], atol=1e-5)


def check_guide_acted_h_times(env, horizon: int, guide_action, length: int = LENGTH) -> int:
    """
    Per sub-env: learn()'s own first episode was restarted before its first step; every later episode starts with
    exactly ``horizon`` guide actions, then only learner actions.

    :return: number of episodes the guide rolled in
    """
    rolled_in = 0
    for episodes in env.get_attr("episode_actions"):
        assert episodes[0] == []
        for episode in episodes[1:]:
            assert all(action == guide_action for action in episode[:horizon])
            assert all(action != guide_action for action in episode[horizon:])
            assert len(episode) >= horizon
            rolled_in += 1
        assert all(len(episode) == length for episode in episodes[1:-1])
    return rolled_in


@pytest.mark.parametrize("vec_env_cls", [DummyVecEnv, SubprocVecEnv])
def test_ppo_buffer_holds_only_learner_steps_and_the_guide_acts_h_times_per_episode(vec_env_cls, tmp_path):
    env = make_vec_env(
        CountingEnv,
        n_envs=2,
        seed=0,
        env_kwargs={"episode_length": LENGTH},
        vec_env_cls=vec_env_cls,
        vec_env_kwargs=FORKED if vec_env_cls is SubprocVecEnv else None,
    )
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=32, n_epochs=2, policy_kwargs={"net_arch": [8]}, seed=0)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    recorder = BufferRecorder()
    jsrl = callback(ConstantGuide(GUIDE_ACTION))
    model.learn(64, callback=CallbackList([jsrl, recorder]))
    check_buffer(recorder, H)
    rolled_in = check_guide_acted_h_times(env, H, [GUIDE_ACTION])
    assert model.jsrl_state["guide_steps"] == H * rolled_in
    assert model.jsrl_state["roll_in"] == "hidden"
    # The Monitor inside each sub-env sees whole episodes: guide steps and learner steps.
    assert {info["l"] for info in model.ep_info_buffer} == {LENGTH}
    pd = pytest.importorskip("pandas", reason='reads the CSV log with pandas, of the "bench" extra: pip install -e ".[bench]"')
    last = pd.read_csv(tmp_path / "progress.csv").iloc[-1]
    assert last["jsrl/env_steps"] == 64 + H * rolled_in and last["jsrl/guide_steps"] == H * rolled_in
    env.close()


def test_a2c_with_dict_image_observations_and_discrete_actions():
    env = make_vec_env(
        CountingEnv, n_envs=2, seed=0, env_kwargs={"episode_length": LENGTH, "discrete": True, "obs_type": "dict"}
    )
    seen = []

    def guide(obs):
        seen.append(obs["image"].shape)
        return np.full(len(obs["vector"]), 2, dtype=np.int64)

    model = A2C("MultiInputPolicy", env, n_steps=8, policy_kwargs={"net_arch": [8]}, seed=0)
    recorder = BufferRecorder()
    model.learn(32, callback=CallbackList([callback(guide, env_kwargs={"discrete": True, "obs_type": "dict"}), recorder]))
    check_buffer(recorder, H)
    for rollout in recorder.rollouts:
        # Rolled-in observations sit in the right rows of the batch: the image (channel-first for the learner) agrees.
        np.testing.assert_array_equal(rollout["observations"]["image"][:, :, 0, 0, 0], step_index(rollout["observations"]))
    # The guide sees raw, channel-last batches: in training all sub-envs' (the eval env's alone when measuring H1).
    assert (2, 36, 36, 3) in seen and {shape[1:] for shape in seen} == {(36, 36, 3)}


def test_episodes_that_end_during_the_roll_in_are_never_shown_to_the_learner_but_are_logged():
    # JSRL-Random over {1, LENGTH}: a roll-in of LENGTH steps ends its episode, which starts again with a new draw.
    env = make_vec_env(CountingEnv, n_envs=2, seed=0, env_kwargs={"episode_length": LENGTH})
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=32, n_epochs=1, policy_kwargs={"net_arch": [8]}, seed=0)
    recorder = BufferRecorder()
    model.learn(
        64, callback=CallbackList([callback(ConstantGuide(GUIDE_ACTION), strategy="random", horizons=[1, LENGTH]), recorder])
    )
    check_buffer(recorder, 1)
    episodes = [episode for per_env in env.get_attr("episode_actions") for episode in per_env[1:]]
    guide_only = [episode for episode in episodes if episode == [[GUIDE_ACTION]] * LENGTH]
    assert guide_only and len(guide_only) < len(episodes)
    finished = sum(len(lengths) for lengths in env.get_attr("episode_lengths"))
    # SB3's episode statistics have every finished episode, those that ended during a roll-in too.
    assert len(model.ep_info_buffer) == finished
    assert {info["l"] for info in model.ep_info_buffer} == {LENGTH}


def test_a_horizon_that_outlasts_every_episode_is_an_error():
    env = JSRLVecEnvWrapper(DummyVecEnv([lambda: CountingEnv(3)]), ConstantGuide(1.0), horizon=3, roll_in="hidden")
    with pytest.raises(RuntimeError, match="outlasts the episodes"):
        env.reset()


def test_hidden_roll_in_batches_the_guide_over_sub_envs_that_start_together():
    venv = DummyVecEnv([lambda: CountingEnv(LENGTH) for _ in range(3)])
    guide = ConstantGuide(GUIDE_ACTION)
    roll_in = HiddenRollIn(venv, GuideAdapter(guide, venv))
    obs = venv.reset()
    rolled, horizons, ended, steps = roll_in.run(
        obs, np.array([0, 2]), np.array([2, 3]), lambda n: np.zeros(n, dtype=np.int64)
    )
    np.testing.assert_array_equal(rolled[:, 0], [2, 0, 3])  # sub-env 1 is not touched
    np.testing.assert_array_equal(horizons, [2, 3])
    assert ended == [[], []] and obs[:, 0].tolist() == [0, 0, 0]  # the caller's batch is left as it was
    assert guide.calls == 3 and steps == 5  # one guide call per step for both sub-envs


def test_recurrent_ppo_sees_only_learner_steps():
    env = make_vec_env(CountingEnv, n_envs=2, seed=0, env_kwargs={"episode_length": LENGTH})
    policy_kwargs = {"net_arch": [8], "lstm_hidden_size": 8}
    model = RecurrentPPO("MlpLstmPolicy", env, n_steps=16, batch_size=32, n_epochs=1, policy_kwargs=policy_kwargs, seed=0)
    recorder = BufferRecorder(check_log_probs=False)
    model.learn(64, callback=CallbackList([callback(ConstantGuide(GUIDE_ACTION)), recorder]))
    # episode_start at the first learner step is what resets RecurrentPPO's LSTM state there.
    check_buffer(recorder, H)
    check_guide_acted_h_times(env, H, [GUIDE_ACTION])


@pytest.mark.parametrize("multi_discrete", [False, True])
def test_maskable_ppo_masks_the_learner_and_checks_the_guide(multi_discrete):
    env = make_vec_env(
        MaskedCountingEnv, n_envs=2, seed=0, env_kwargs={"episode_length": LENGTH, "multi_discrete": multi_discrete}
    )
    action = [2, 1] if multi_discrete else 2

    def guide(obs):
        return np.array([action] * len(obs), dtype=np.int64)

    model = MaskablePPO("MlpPolicy", env, n_steps=16, batch_size=32, n_epochs=1, policy_kwargs={"net_arch": [8]}, seed=0)
    recorder = BufferRecorder(check_log_probs=False)
    jsrl = callback(guide, eval_env=MaskedCountingEnv(LENGTH, multi_discrete=multi_discrete))
    model.learn(64, callback=CallbackList([jsrl, recorder]))
    check_buffer(recorder, H)
    for rollout in recorder.rollouts:
        assert not (rollout["actions"][..., 0] == 1).any()  # masked for the learner
    episodes = [episode for per_env in env.get_attr("episode_actions") for episode in per_env[1:]]
    assert all(episode[:H] == [action] * H for episode in episodes)


def test_a_guide_action_the_mask_forbids_is_an_error():
    env = DummyVecEnv([lambda: MaskedCountingEnv(LENGTH)])
    wrapper = JSRLVecEnvWrapper(env, ConstantGuide(1, discrete=True), horizon=H, roll_in="hidden")
    with pytest.raises(ValueError, match="action mask forbids"):
        wrapper.reset()


def test_multi_discrete_actions():
    env = make_vec_env(MaskedCountingEnv, n_envs=2, seed=0, env_kwargs={"episode_length": LENGTH, "multi_discrete": True})
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=32, n_epochs=1, policy_kwargs={"net_arch": [8]}, seed=0)
    recorder = BufferRecorder()
    jsrl = callback(lambda obs: np.tile([2, 0], (len(obs), 1)), eval_env=MaskedCountingEnv(LENGTH, multi_discrete=True))
    model.learn(32, callback=CallbackList([jsrl, recorder]))
    check_buffer(recorder, H)


def test_the_wrapper_route_rolls_in_without_a_callback_and_with_one():
    env = JSRLVecEnvWrapper(
        make_vec_env(CountingEnv, n_envs=2, seed=0, env_kwargs={"episode_length": LENGTH}),
        ConstantGuide(GUIDE_ACTION),
        horizon=H,
        roll_in="hidden",
    )
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=32, n_epochs=1, policy_kwargs={"net_arch": [8]}, seed=0)
    recorder = BufferRecorder()
    model.learn(32, callback=recorder)
    check_buffer(recorder, H)
    recorder = BufferRecorder()
    model.learn(
        32,
        callback=CallbackList(
            [JSRLCallback(eval_env=Monitor(CountingEnv(LENGTH)), horizons=[3], n_guide_episodes=1), recorder]
        ),
    )
    check_buffer(recorder, 3)


def test_resume_continues_the_curriculum_the_roll_in_and_the_guide_step_count(tmp_path):
    env = make_vec_env(CountingEnv, n_envs=2, seed=0, env_kwargs={"episode_length": LENGTH})
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=32, n_epochs=1, policy_kwargs={"net_arch": [8]}, seed=0)
    model.learn(64, callback=callback(ConstantGuide(GUIDE_ACTION), horizons=[H, 1], eval_freq=32, window=1, threshold=-1.0))
    state = model.jsrl_state
    assert state["curriculum"]["stage"] == 1 and state["roll_in"] == "hidden" and state["guide_steps"] > 0
    model.save(tmp_path / "ppo")

    loaded = PPO.load(tmp_path / "ppo", env=env)
    recorder = BufferRecorder()
    resumed = callback(ConstantGuide(GUIDE_ACTION), horizons=[H, 1], eval_freq=32, window=1, threshold=-1.0)
    loaded.learn(32, reset_num_timesteps=False, callback=CallbackList([resumed, recorder]))
    # load() discards the last observations, so learn() resets the env: those episodes are rolled in with stage 1's h.
    check_buffer(recorder, 1)
    assert loaded.num_timesteps == 96
    assert loaded.jsrl_state["guide_steps"] > state["guide_steps"]
    with pytest.raises(ValueError, match="roll_in='hidden'"):
        loaded.learn(16, reset_num_timesteps=False, callback=callback(ConstantGuide(GUIDE_ACTION), roll_in="visible"))


def test_off_policy_learners_can_choose_the_hidden_roll_in():
    env = make_vec_env(CountingEnv, n_envs=1, seed=0, env_kwargs={"episode_length": LENGTH, "discrete": True})
    model = DQN("MlpPolicy", env, learning_starts=10, buffer_size=200, policy_kwargs={"net_arch": [8]}, seed=0)
    model.learn(60, callback=callback(ConstantGuide(2, discrete=True), env_kwargs={"discrete": True}, roll_in="hidden"))
    stored = model.replay_buffer.observations[: model.replay_buffer.pos, 0, 0]
    assert (stored >= H).all() and (stored == H).any()
    assert model.jsrl_state["roll_in"] == "hidden"


@pytest.mark.parametrize(
    "make_model, kwargs, wrap, message",
    [
        ("ppo", {"roll_in": "visible"}, None, "PPO is on-policy"),
        ("ppo", {}, "visible", "PPO is on-policy"),
        ("ppo", {"roll_in": "visible"}, "hidden", "roll_in='visible'.*roll_in='hidden'"),
        ("ppo", {"warm_start": True}, None, "need an off-policy learner"),
    ],
)
def test_wrong_roll_ins_are_refused(make_model, kwargs, wrap, message):
    env = make_vec_env(CountingEnv, seed=0)
    guide = ConstantGuide(1.0)
    if wrap is not None:
        env = JSRLVecEnvWrapper(env, guide, roll_in=wrap)
        guide = None
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=16, policy_kwargs={"net_arch": [8]})
    with pytest.raises(ValueError, match=message):
        model.learn(16, callback=callback(guide, **kwargs))


def test_bad_roll_in_arguments_are_refused():
    with pytest.raises(ValueError, match="roll_in must be one of"):
        JSRLCallback(ConstantGuide(1.0), roll_in="sideways")
    with pytest.raises(ValueError, match="must wrap the base VecEnv"):
        JSRLVecEnvWrapper(VecMonitor(DummyVecEnv([CountingEnv])), ConstantGuide(1.0), roll_in="hidden")


@pytest.mark.slow
def test_ppo_with_jsrl_opens_the_combination_lock():
    # 4 ** 6 = 4096 combinations: PPO alone essentially never sees the reward in this budget; with JSRL it must.
    lock = {"horizon": 6, "n_actions": 4}
    env = make_vec_env("sb3_jsrl/CombinationLock-v0", n_envs=4, seed=0, env_kwargs=lock)
    eval_env = Monitor(gym.make("sb3_jsrl/CombinationLock-v0", **lock))
    guide = CombinationLockGuide.from_env(eval_env, epsilon=0.1, seed=0)
    ppo_kwargs = {"n_steps": 64, "batch_size": 64, "n_epochs": 10, "learning_rate": 3e-3, "ent_coef": 0.01}
    model = PPO("MlpPolicy", env, policy_kwargs={"net_arch": [16]}, seed=0, **ppo_kwargs)
    jsrl = JSRLCallback(guide, eval_env=eval_env, n_stages=3, eval_freq=500, n_guide_episodes=20)
    model.learn(12_000, callback=jsrl)  # it opened the lock at ~8k steps with this seed
    assert jsrl.curriculum.stage == 2  # h = 0: the learner alone
    success, _ = evaluate_policy(model, eval_env, n_eval_episodes=1)  # deterministic lock and learner: one is exact
    assert success == 1.0


class Interrupt(BaseCallback):
    """Raises KeyboardInterrupt on the step at which num_timesteps reaches ``at`` (after the callbacks before it)."""

    def __init__(self, at: int) -> None:
        super().__init__()
        self.at = at

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.at:
            raise KeyboardInterrupt
        return True


def test_once_an_interrupted_learn_is_over_the_guide_never_acts_again():
    env = make_vec_env(CountingEnv, n_envs=2, seed=0, env_kwargs={"episode_length": LENGTH})
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=32, n_epochs=1, policy_kwargs={"net_arch": [8]}, seed=0)
    guide = ConstantGuide(GUIDE_ACTION)
    with pytest.raises(KeyboardInterrupt):
        model.learn(64, callback=CallbackList([callback(guide, horizons=[LENGTH - 1]), Interrupt(at=20)]))
    calls = guide.calls
    # The env the model keeps (with the wrapper an interrupted learn leaves behind): no roll-in, whole episodes.
    evaluate_policy(model, model.get_env(), n_eval_episodes=4)
    assert guide.calls == calls
    episodes = [episode for per_env in env.get_attr("episode_actions") for episode in per_env]
    assert all(step != [GUIDE_ACTION] for step in episodes[-1])


def test_after_a_roll_in_that_outlasts_the_episodes_a_later_learn_works():
    env = make_vec_env(CountingEnv, n_envs=1, seed=0, env_kwargs={"episode_length": 3})
    model = PPO("MlpPolicy", env, n_steps=8, batch_size=8, n_epochs=1, policy_kwargs={"net_arch": [8]}, seed=0)
    with pytest.raises(RuntimeError, match="100 episodes in a row of sub-env 0 ended during the guide's roll-in"):
        model.learn(16, callback=callback(ConstantGuide(1.0), horizons=[3]))
    model.learn(16, reset_num_timesteps=False)
    assert model.num_timesteps >= 16
    jsrl = callback(ConstantGuide(1.0), horizons=[1])
    model.learn(16, callback=jsrl, reset_num_timesteps=False)
    assert model.jsrl_state["guide_steps"] > 0
