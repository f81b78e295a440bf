import numpy as np
import pytest
from counting_env import FORKED, ConstantGuide, CountingEnv
from gymnasium import spaces
from sb3_contrib import RecurrentPPO
from stable_baselines3 import DQN
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

from sb3_jsrl import JSRLVecEnvWrapper

GUIDE_ACTION = 1.5
LEARNER_ACTION = -0.5


def make_venv(lengths, vec_env_cls=DummyVecEnv, **env_kwargs):
    env_fns = [lambda length=length: CountingEnv(episode_length=length, **env_kwargs) for length in lengths]
    return SubprocVecEnv(env_fns, **FORKED) if vec_env_cls is SubprocVecEnv else vec_env_cls(env_fns)


def run(env: JSRLVecEnvWrapper, n_steps: int, on_step=None):
    """Step with the learner's constant action; return per step the (t, guide_acted, received_action) of each sub-env."""
    obs = env.reset()
    records = []
    for step in range(n_steps):
        if on_step is not None:
            on_step(step, env)
        t = obs[:, 0].astype(int)
        obs, _, _, infos = env.step(np.full((env.num_envs, 1), LEARNER_ACTION, dtype=np.float32))
        records.append([(t[i], info["guide_acted"], info["received_action"]) for i, info in enumerate(infos)])
        assert env.guide_acted == any(info["guide_acted"] for info in infos)
        np.testing.assert_array_equal(env.episode_steps, obs[:, 0].astype(int))
    return records


@pytest.mark.parametrize("vec_env_cls", [DummyVecEnv, SubprocVecEnv])
@pytest.mark.parametrize("truncate", [False, True])
def test_guide_acts_for_exactly_the_first_h_steps_of_every_episode(vec_env_cls, truncate):
    env = JSRLVecEnvWrapper(make_venv([3, 5, 7], vec_env_cls, truncate=truncate), ConstantGuide(GUIDE_ACTION), horizon=2)
    records = run(env, 40)
    for step_records in records:
        for t, guide_acted, received in step_records:
            assert guide_acted == (t < 2)
            assert received == pytest.approx(GUIDE_ACTION if t < 2 else LEARNER_ACTION)
    # Each sub-env went through several episodes at its own pace.
    assert sum(t == 0 for t, _, _ in (r[0] for r in records)) > 10
    env.close()


def test_horizon_beyond_the_episode_means_the_guide_plays_it_all_and_zero_means_never():
    guide = ConstantGuide(GUIDE_ACTION)
    env = JSRLVecEnvWrapper(make_venv([4, 6]), guide, horizon=100)
    assert all(acted for step in run(env, 12) for _, acted, _ in step)
    env.horizon = 0
    run(env, 12)  # reset() applies the new horizon at once
    calls = guide.calls
    run(env, 12)
    assert guide.calls == calls


def test_new_horizon_applies_from_each_sub_envs_next_episode_only():
    env = JSRLVecEnvWrapper(make_venv([4, 6]), ConstantGuide(GUIDE_ACTION), horizon=3)

    def change_at_step_2(step, wrapper):
        if step == 2:
            wrapper.horizon = 0

    records = run(env, 14, on_step=change_at_step_2)
    # Sub-env 0 (length 4) is in its first episode for steps 0-3, sub-env 1 (length 6) for steps 0-5.
    assert [acted for _, acted, _ in (r[0] for r in records[:4])] == [True, True, True, False]
    assert [acted for _, acted, _ in (r[1] for r in records[:6])] == [True, True, True, False, False, False]
    assert not any(r[0][1] for r in records[4:]) and not any(r[1][1] for r in records[6:])


def test_one_sub_env_ending_does_not_reset_another_ones_counter():
    env = JSRLVecEnvWrapper(make_venv([2, 9]), ConstantGuide(GUIDE_ACTION), horizon=5)
    records = run(env, 9)
    assert [acted for _, acted, _ in (r[1] for r in records)] == [True] * 5 + [False] * 4


def test_random_horizons_are_drawn_per_sub_env_and_per_episode():
    env = JSRLVecEnvWrapper(make_venv([6, 6, 6]), ConstantGuide(GUIDE_ACTION), seed=0)
    env.random_horizons = [0, 2, 4]
    records = run(env, 6 * 40)
    guide_steps = np.array([[sum(r[i][1] for r in records[k : k + 6]) for i in range(3)] for k in range(0, len(records), 6)])
    assert set(np.unique(guide_steps)) == {0, 2, 4}
    # Independent per sub-env: in some episode the three sub-envs drew different horizons.
    assert any(len(set(row)) > 1 for row in guide_steps)
    # Every value shows up for every sub-env.
    assert all(set(guide_steps[:, i]) == {0, 2, 4} for i in range(3))


def test_guide_is_called_only_when_some_sub_env_needs_it():
    guide = ConstantGuide(GUIDE_ACTION)
    env = JSRLVecEnvWrapper(make_venv([5, 5]), guide, horizon=2)
    run(env, 10)
    assert guide.calls == 4


def test_box_guide_actions_are_clipped_and_infos_report_the_executed_action():
    env = JSRLVecEnvWrapper(make_venv([5]), ConstantGuide(7.0), horizon=1)
    env.reset()
    _, _, _, infos = env.step(np.zeros((1, 1), dtype=np.float32))
    assert infos[0]["received_action"] == 2.0
    np.testing.assert_array_equal(infos[0]["executed_action"], [2.0])


@pytest.mark.parametrize("obs_type", ["image", "dict"])
def test_discrete_actions_with_image_and_dict_observations(obs_type):
    env = JSRLVecEnvWrapper(make_venv([4, 3], discrete=True, obs_type=obs_type), ConstantGuide(2, discrete=True), horizon=2)
    env.reset()
    for _ in range(6):
        _, _, _, infos = env.step(np.zeros(2, dtype=np.int64))
        for info in infos:
            assert info["received_action"] == (2 if info["guide_acted"] else 0)


def test_the_callers_action_array_is_not_modified():
    env = JSRLVecEnvWrapper(make_venv([5]), ConstantGuide(GUIDE_ACTION), horizon=3)
    env.reset()
    actions = np.full((1, 1), LEARNER_ACTION, dtype=np.float32)
    env.step(actions)
    assert actions[0, 0] == LEARNER_ACTION


def test_discrete_guide_actions_outside_the_space_are_an_error():
    env = JSRLVecEnvWrapper(make_venv([5], discrete=True), ConstantGuide(3, discrete=True), horizon=3)
    env.reset()
    with pytest.raises(ValueError, match="outside the action space"):
        env.step(np.zeros(1, dtype=np.int64))


def test_guide_batch_of_the_wrong_shape_is_an_error():
    env = JSRLVecEnvWrapper(make_venv([5, 5]), lambda obs: np.zeros((1, 1)), horizon=3)
    env.reset()
    with pytest.raises(ValueError, match=r"shape \(1, 1\), expected \(2, 1\)"):
        env.step(np.zeros((2, 1), dtype=np.float32))


def test_sb3_guide_with_other_spaces_is_refused_naming_both_spaces():
    guide = DQN("MlpPolicy", CountingEnv(discrete=True), buffer_size=100, policy_kwargs={"net_arch": [8]})
    with pytest.raises(ValueError, match=r"has action_space Discrete\(3\), but the env has Box"):
        JSRLVecEnvWrapper(make_venv([5]), guide)


def test_negative_horizon_and_bad_guides_are_refused():
    with pytest.raises(ValueError, match="horizon must be a non-negative"):
        JSRLVecEnvWrapper(make_venv([5]), ConstantGuide(0.0), horizon=-1)
    with pytest.raises(TypeError, match="guide must be"):
        JSRLVecEnvWrapper(make_venv([5]), 42)  # type: ignore[arg-type]
    env = JSRLVecEnvWrapper(make_venv([5]), ConstantGuide(0.0))
    with pytest.raises(ValueError, match="horizons must be non-negative"):
        env.random_horizons = [3, -1]


class RecordingRecurrentGuide:
    """A recurrent guide that records the episode starts it is given and counts steps in its state."""

    observation_space = CountingEnv().observation_space
    action_space = CountingEnv().action_space

    def __init__(self):
        self.episode_starts = []

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        self.episode_starts.append(episode_start.copy())
        steps = np.zeros(len(observation)) if state is None else state[0]
        steps = np.where(episode_start, 0, steps) + 1
        return np.full((len(observation), 1), GUIDE_ACTION, dtype=np.float32), (steps,)


def test_recurrent_guide_state_is_kept_per_sub_env_and_reset_at_episode_starts():
    guide = RecordingRecurrentGuide()
    env = JSRLVecEnvWrapper(make_venv([3, 4]), guide, horizon=10)
    records = run(env, 12)
    starts = np.array(guide.episode_starts)
    t = np.array([[r[i][0] for i in range(2)] for r in records])
    np.testing.assert_array_equal(starts, t == 0)


def test_a_real_recurrent_sb3_model_can_guide():
    venv = make_venv([5, 5])
    guide = RecurrentPPO("MlpLstmPolicy", CountingEnv(), n_steps=8, policy_kwargs={"lstm_hidden_size": 4, "net_arch": [4]})
    env = JSRLVecEnvWrapper(venv, guide, horizon=3)
    observations = env.reset()
    state, episode_start = None, np.ones(2, dtype=bool)
    for step in range(8):
        # The guide's own LSTM, run beside the wrapper with the same episode starts, gives the executed actions.
        expected, state = guide.predict(observations, state=state, episode_start=episode_start, deterministic=True)
        observations, _, dones, infos = env.step(np.zeros((2, 1), dtype=np.float32))
        guide_step = step % 5 < 3
        assert [info["guide_acted"] for info in infos] == [guide_step, guide_step]
        if guide_step:
            np.testing.assert_allclose(np.stack([info["executed_action"] for info in infos]), expected, atol=1e-6)
        episode_start = dones


def test_sb3_guide_on_channel_first_images_accepts_the_raw_channel_last_env():
    image_env = CountingEnv(discrete=True, obs_type="image")
    guide = DQN("CnnPolicy", image_env, buffer_size=100, policy_kwargs={"net_arch": [8]})
    assert guide.observation_space.shape == (3, 36, 36)
    env = JSRLVecEnvWrapper(make_venv([5], discrete=True, obs_type="image"), guide, horizon=2)
    observations = env.reset()
    for _ in range(2):
        expected, _ = guide.predict(observations, deterministic=True)
        observations, _, _, infos = env.step(np.full(1, 2 - int(expected[0]), dtype=np.int64))
        assert infos[0]["guide_acted"] and infos[0]["executed_action"] == expected[0]
    assert isinstance(env.observation_space, spaces.Box)


def test_horizon_set_after_reset_and_before_the_first_step_applies_to_that_episode():
    env = JSRLVecEnvWrapper(make_venv([4, 6]), ConstantGuide(GUIDE_ACTION), horizon=0)
    env.reset()
    env.horizon = 2
    _, _, _, infos = env.step(np.zeros((2, 1), dtype=np.float32))
    assert all(info["guide_acted"] for info in infos)
    env.horizon = 0  # the episodes under way keep h = 2
    _, _, _, infos = env.step(np.zeros((2, 1), dtype=np.float32))
    assert all(info["guide_acted"] for info in infos)
