"""QT-Opt (sb3_jsrl.qtopt): an SB3 algorithm for Box actions, its CEM, its target, its files, and JSRL with it."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from counting_env import ConstantGuide, CountingEnv
from gymnasium import spaces
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure
from stable_baselines3.common.torch_layers import FlattenExtractor
from zoo_support import train_in_zoo

from sb3_jsrl import JSRLCallback, load_guide
from sb3_jsrl.common.model_loading import load_model
from sb3_jsrl.data.offline import OfflineMixedReplayBuffer
from sb3_jsrl.envs.known_expert import KnownExpertEnv
from sb3_jsrl.qtopt import QTOpt, cem_maximise

TINY = {"net_arch": [8]}


def tiny_qtopt(env, **kwargs) -> QTOpt:
    settings = dict(learning_starts=20, buffer_size=500, batch_size=8, policy_kwargs=TINY, seed=0)
    return QTOpt("MlpPolicy", env, **{**settings, **kwargs})


class TargetEnv(gym.Env):
    """One-step continuous bandit: observe a target x ~ U(-1, 1)^dim, act a in ``[low, high]``, reward ``-|a - x|^2``."""

    def __init__(self, dim: int = 1, low: float = -1.0, high: float = 1.0) -> None:
        self.observation_space = spaces.Box(-1.0, 1.0, (dim,), dtype=np.float32)
        self.action_space = spaces.Box(low, high, (dim,), dtype=np.float32)
        self.target = np.zeros(dim, dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.target = self.np_random.uniform(-1.0, 1.0, self.observation_space.shape).astype(np.float32)
        return self.target, {}

    def step(self, action):
        return self.target, -float(np.sum((np.asarray(action) - self.target) ** 2)), True, False, {}


class RowCountingExtractor(FlattenExtractor):
    """SB3's FlattenExtractor counting the observations it encodes."""

    def __init__(self, observation_space: spaces.Space) -> None:
        super().__init__(observation_space)
        self.rows = 0

    def forward(self, observations: th.Tensor) -> th.Tensor:
        self.rows += len(observations)
        return super().forward(observations)


@pytest.mark.parametrize("policy, obs_type", [("MlpPolicy", "vector"), ("CnnPolicy", "image"), ("MultiInputPolicy", "dict")])
def test_run(policy, obs_type):
    kwargs = {"features_extractor_kwargs": {"features_dim": 8}} if policy == "CnnPolicy" else {}
    model = QTOpt(
        policy,
        make_vec_env(CountingEnv, n_envs=2, env_kwargs={"obs_type": obs_type}),
        learning_starts=10,
        buffer_size=100,
        batch_size=4,
        policy_kwargs={**TINY, **kwargs},
        seed=0,
    )
    model.learn(40)
    assert model.num_timesteps == 40 and model._n_updates > 0


@pytest.mark.parametrize("action_space", [spaces.Discrete(3), spaces.MultiBinary(2)])
def test_only_box_actions_with_finite_bounds(action_space):
    env = CountingEnv()
    env.action_space = action_space
    with pytest.raises(TypeError, match="Box action spaces"):
        QTOpt("MlpPolicy", env)
    env.action_space = spaces.Box(-np.inf, np.inf, (1,), dtype=np.float32)
    with pytest.raises(ValueError, match="finite action bounds"):
        QTOpt("MlpPolicy", env)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"loss": "mse"}, "loss must be one of"),
        ({"exploration_epsilon": 1.5}, "exploration_epsilon"),
        ({"target_lag_interval": 0}, "target_lag_interval"),
        ({"cem_elites": 65}, r"cem_elites \(65\) must not exceed cem_samples \(64\)"),
        ({"cem_iterations": 0}, "cem_iterations must be a positive whole number"),
        ({"policy_kwargs": {"cem_samples": 8}}, "as QTOpt's own arguments"),
        ({"policy_kwargs": {"net_arch": []}}, "net_arch must be a non-empty list"),
    ],
)
def test_bad_settings_are_refused_with_a_message(kwargs, match):
    with pytest.raises(ValueError, match=match):
        QTOpt("MlpPolicy", TargetEnv(), **kwargs)


def test_cross_entropy_needs_rewards_in_the_unit_interval():
    model = tiny_qtopt(TargetEnv(), loss="cross_entropy", learning_starts=8)
    with pytest.raises(ValueError, match=r"needs rewards in \[0, 1\]"):
        model.learn(30)  # TargetEnv's rewards are <= 0 and mostly < 0


@pytest.mark.parametrize("dim, low, high", [(1, -1.0, 1.0), (1, -3.0, 5.0), (3, -2.0, 0.5)])
def test_predict(dim, low, high):
    env = TargetEnv(dim, low, high)
    model = tiny_qtopt(env, exploration_epsilon=0.5)
    observation, _ = env.reset(seed=0)
    batch = np.stack([env.observation_space.sample() for _ in range(7)])
    for deterministic in (True, False):
        single, _ = model.predict(observation, deterministic=deterministic)
        assert single.shape == (dim,)
        actions, _ = model.predict(batch, deterministic=deterministic)
        assert actions.shape == (7, dim) and actions.dtype == np.float32
        assert np.all(actions >= low) and np.all(actions <= high)


def test_deterministic_actions_are_the_seeded_cem_argmax():
    env = TargetEnv(3)
    batch = np.stack([env.observation_space.sample() for _ in range(5)])
    model, twin = tiny_qtopt(env), tiny_qtopt(env)
    first, _ = model.predict(batch, deterministic=True)
    th.manual_seed(123)  # the global generator does not matter for deterministic actions
    np.testing.assert_array_equal(model.predict(batch, deterministic=True)[0], first)
    np.testing.assert_array_equal(twin.predict(batch, deterministic=True)[0], first)
    # The stochastic ones draw fresh candidates (the CEM's own noise), and another cem_seed other candidates.
    assert not np.array_equal(model.predict(batch, deterministic=False)[0], first)
    other_seed = tiny_qtopt(env, policy_kwargs={**TINY, "cem_seed": 1})
    assert not np.array_equal(other_seed.predict(batch, deterministic=True)[0], first)


def test_cem_finds_the_maximum_of_a_known_function_for_every_state_at_once():
    peaks = th.tensor([[0.5, -0.3], [-0.9, 0.9], [0.0, 0.2]])

    def objective(candidates):
        return -((candidates - peaks.unsqueeze(1)) ** 2).sum(dim=-1)

    generator = th.Generator().manual_seed(0)
    actions, values = cem_maximise(
        objective, 3, 2, iterations=2, samples=64, elites=6, device=th.device("cpu"), generator=generator
    )
    np.testing.assert_allclose(actions, peaks, atol=0.15)
    np.testing.assert_allclose(values, objective(actions.unsqueeze(1)).squeeze(1))
    one_iteration, _ = cem_maximise(objective, 3, 2, 1, 64, 6, th.device("cpu"), th.Generator().manual_seed(0))
    # The Gaussian refit of the second iteration improves on the uniform first: closer for every state.
    assert (th.linalg.norm(actions - peaks, dim=1) <= th.linalg.norm(one_iteration - peaks, dim=1)).all()


def test_the_target_encodes_each_next_state_once_per_target_network():
    model = tiny_qtopt(TargetEnv(2), batch_size=16, policy_kwargs={**TINY, "features_extractor_class": RowCountingExtractor})
    model.learn(20)  # fills the buffer, no update yet
    networks = (model.q_net, model.q_net_target, model.q_net_lagged)
    before = [network.features_extractor.rows for network in networks]
    model.train(gradient_steps=1, batch_size=16)
    # 2 CEM iterations of 64 candidates for 16 next states: still 16 encodings by each network.
    assert [network.features_extractor.rows - count for network, count in zip(networks, before, strict=True)] == [16, 16, 16]


def test_targets_polyak_average_and_the_lagged_copy_trails_them():
    model = tiny_qtopt(TargetEnv(), tau=0.5, target_lag_interval=3, learning_starts=10, batch_size=4)
    model.learn(10)

    def weights(network):
        return th.cat([parameter.detach().flatten() for parameter in network.parameters()]).clone()

    for update in range(1, 7):
        previous_target = weights(model.q_net_target)
        model.train(gradient_steps=1, batch_size=4)
        online, target, lagged = weights(model.q_net), weights(model.q_net_target), weights(model.q_net_lagged)
        th.testing.assert_close(target, 0.5 * online + 0.5 * previous_target)
        if update % 3 == 0:  # copied from the target before its Polyak step
            th.testing.assert_close(lagged, previous_target)
        assert not th.equal(lagged, target)


def test_save_load(tmp_path):
    env = TargetEnv(2, -2.0, 3.0)
    model = tiny_qtopt(env, loss="huber", cem_samples=16, cem_elites=4, exploration_epsilon=0.2)
    model.learn(40)
    model.save(tmp_path / "qtopt.zip")
    batch = np.stack([env.observation_space.sample() for _ in range(6)])
    expected, _ = model.predict(batch, deterministic=True)
    loaded = QTOpt.load(tmp_path / "qtopt.zip", env=env)
    np.testing.assert_array_equal(loaded.predict(batch, deterministic=True)[0], expected)
    assert (loaded.cem_samples, loaded.policy.cem_samples, loaded.exploration_epsilon) == (16, 16, 0.2)
    for key, value in model.q_net_lagged.state_dict().items():
        th.testing.assert_close(loaded.q_net_lagged.state_dict()[key], value)
    loaded.learn(20, reset_num_timesteps=False)  # and trains on
    # Loaded without unpickling (the guide path): the same actions.
    safe = load_model(QTOpt, tmp_path / "qtopt.zip", env=env)
    np.testing.assert_array_equal(safe.predict(batch, deterministic=True)[0], expected)
    assert safe.policy.cem_samples == 16


def test_qtopt_guide_files_load_by_spec_without_unpickling(tmp_path):
    venv = make_vec_env(TargetEnv)
    model = tiny_qtopt(venv)
    model.save(tmp_path / "guide.zip")
    guide = load_guide(f"qtopt:{tmp_path / 'guide.zip'}", venv=venv)
    batch = np.stack([venv.observation_space.sample() for _ in range(5)])
    np.testing.assert_array_equal(guide.predict(batch, deterministic=True)[0], model.predict(batch, deterministic=True)[0])
    with pytest.raises(ValueError, match="trusted=True"):
        load_guide(f"qtopt:{tmp_path / 'guide.zip'}")  # no env to take the spaces from


def test_set_env_and_logging_like_dqn(tmp_path):
    model = tiny_qtopt(TargetEnv())
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(60, log_interval=1)
    model.set_env(make_vec_env(TargetEnv, seed=1))
    model.learn(20, reset_num_timesteps=False)
    header = (tmp_path / "progress.csv").read_text().splitlines()[0].split(",")
    assert {"train/loss", "train/q_value", "train/target_q_value", "train/n_updates", "rollout/exploration_rate"} <= set(
        header
    )


def test_epsilon_one_explores_uniformly_and_zero_never():
    env = TargetEnv(1, 0.0, 10.0)
    batch = np.zeros((400, 1), dtype=np.float32)
    explorer = tiny_qtopt(env, exploration_epsilon=1.0)
    actions, _ = explorer.predict(batch, deterministic=False)
    # Uniform over [0, 10]: every tenth of the box is hit (a CEM argmax of an untrained net would cluster).
    assert len(np.unique(np.floor(actions))) == 10
    greedy = tiny_qtopt(env, exploration_epsilon=0.0, cem_exploration=False)
    np.testing.assert_array_equal(greedy.predict(batch)[0], greedy.predict(batch, deterministic=True)[0])


def test_offline_mixed_replay_buffer(tmp_path):
    from bc_support import expert_dataset

    dataset = expert_dataset("test/qtopt-v0", n_episodes=3)
    model = tiny_qtopt(
        KnownExpertEnv(),
        replay_buffer_class=OfflineMixedReplayBuffer,
        replay_buffer_kwargs={"offline_dataset": dataset, "offline_fraction": 0.5},
    )
    model.learn(40)
    assert model.replay_buffer.offline_buffer.size() == 30 and model._n_updates > 0


HORIZON = 2


@pytest.mark.parametrize("roll_in", ["visible", "hidden"])
def test_the_one_added_line_stores_executed_actions(roll_in):
    env = make_vec_env(CountingEnv, n_envs=2, env_kwargs={"episode_length": 5})
    model = tiny_qtopt(env, learning_starts=30, exploration_epsilon=0.3)
    guide_action = 1.0  # in [-2, 2], stored scaled as 0.5
    model.learn(
        120,
        callback=JSRLCallback(
            ConstantGuide(guide_action), eval_env=CountingEnv(), horizons=[HORIZON], eval_freq=10_000, roll_in=roll_in
        ),
    )
    buffer = model.replay_buffer
    t = buffer.observations[: buffer.pos, :, 0].reshape(-1)
    stored = buffer.actions[: buffer.pos, :, 0].reshape(-1)
    executed = buffer.next_observations[: buffer.pos, :, 1].reshape(-1)  # the env's record of the action it received
    np.testing.assert_allclose(stored, executed / 2.0, atol=1e-5)
    if roll_in == "visible":
        np.testing.assert_allclose(stored[t < HORIZON], guide_action / 2.0, atol=1e-6)
        assert (t < HORIZON).any() and not np.allclose(stored[t >= HORIZON], guide_action / 2.0)
    else:
        assert (t >= HORIZON).all()  # the guide's steps never reach the buffer


@pytest.mark.slow
def test_learns_a_one_dimensional_target_task():
    env = make_vec_env(TargetEnv, seed=0)
    model = QTOpt(
        "MlpPolicy",
        env,
        learning_rate=3e-3,
        learning_starts=100,
        batch_size=64,
        policy_kwargs={"net_arch": [32, 32]},
        seed=0,
    )
    observations = np.linspace(-0.9, 0.9, 19, dtype=np.float32)[:, None]

    def mean_error() -> float:
        return float(np.abs(model.predict(observations, deterministic=True)[0] - observations).mean())

    untrained = mean_error()
    model.learn(600)
    # Uniformly random actions miss by 0.67 on average; 600 steps of seeds 0, 1, 2 miss by 0.047, 0.040, 0.023.
    assert mean_error() < 0.15 < untrained


ZOO_CONFIG = """
MountainCarContinuous-v0:
  n_timesteps: 300
  policy: 'MlpPolicy'
  buffer_size: 1000
  batch_size: 16
  learning_starts: 100
  cem_samples: 16
  cem_elites: 4
  policy_kwargs: "dict(net_arch=[16])"
  vec_env_wrapper:
    - sb3_jsrl.JSRLVecEnvWrapper:
        guide: mountain_car
  callback:
    - sb3_jsrl.zoo.ZooJSRLCallback:
        n_stages: 2
        n_guide_episodes: 1
        eval_freq: 150
        n_eval_episodes: 1
"""


@pytest.mark.slow
def test_jsrl_zoo_trains_a_qtopt_jsrl_learner(tmp_path):
    model = QTOpt.load(train_in_zoo(tmp_path, "qtopt_jsrl", "MountainCarContinuous-v0", ZOO_CONFIG))
    assert model.num_timesteps == 300 and model.jsrl_state["strategy"] == "curriculum" and model.cem_samples == 16
