"""The numpy forward pass of SB3 MLP guides: the same deterministic actions as ``predict``, weights followed as they
change, and the torch path kept for every policy it does not cover."""

from collections.abc import Callable

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from sb3_contrib import QRDQN
from stable_baselines3 import A2C, DQN, PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.dqn.policies import DQNPolicy

from sb3_jsrl.common.guides import GuideAdapter
from sb3_jsrl.common.numpy_forward import NumpyMlpForward

CASES = [
    (DQN, "CartPole-v1", {}),
    (SAC, "Pendulum-v1", {}),
    (TD3, "Pendulum-v1", {}),
    (PPO, "CartPole-v1", {}),
    (PPO, "Pendulum-v1", {}),
    (A2C, "CartPole-v1", {"net_arch": [16, 16], "activation_fn": th.nn.ReLU}),
]


def observations(model: BaseAlgorithm, n: int = 256) -> np.ndarray:
    space = model.observation_space
    space.seed(0)
    return np.stack([space.sample() for _ in range(n)])


@pytest.mark.parametrize("algo, env_id, policy_kwargs", CASES)
def test_actions_equal_predict(algo: type[BaseAlgorithm], env_id: str, policy_kwargs: dict) -> None:
    model = algo("MlpPolicy", env_id, policy_kwargs=policy_kwargs, seed=1)
    forward = NumpyMlpForward.of(model)
    assert forward is not None
    obs = observations(model)
    expected, _ = model.predict(obs, deterministic=True)
    actions = forward(obs)
    assert actions.shape == expected.shape
    if isinstance(model.action_space, gym.spaces.Discrete):
        np.testing.assert_array_equal(actions, expected)
    else:
        np.testing.assert_allclose(actions, expected, atol=1e-5)
        assert not np.allclose(actions, actions[0]), "a constant action would not show that the weights are used"


def test_multi_discrete_actions_equal_predict() -> None:
    env = gym.make("CartPole-v1")
    env.action_space = gym.spaces.MultiDiscrete([3, 2, 4])  # type: ignore[assignment]  # only the policy acts here
    model = PPO("MlpPolicy", env, seed=1)
    forward = NumpyMlpForward.of(model)
    assert forward is not None
    obs = observations(model)
    np.testing.assert_array_equal(forward(obs), model.predict(obs, deterministic=True)[0])


def test_weights_changed_in_place_are_followed() -> None:
    model = DQN("MlpPolicy", "CartPole-v1", seed=1)
    other = DQN("MlpPolicy", "CartPole-v1", seed=2)
    forward = NumpyMlpForward.of(model)
    assert forward is not None
    obs = observations(model)
    before = forward(obs)
    model.policy.load_state_dict(other.policy.state_dict())
    after = forward(obs)
    assert not np.array_equal(before, after)
    np.testing.assert_array_equal(after, other.predict(obs, deterministic=True)[0])


def test_training_is_followed() -> None:
    model = SAC("MlpPolicy", "Pendulum-v1", learning_starts=10, seed=1)
    forward = NumpyMlpForward.of(model)
    assert forward is not None
    obs = observations(model)
    before = forward(obs)
    model.learn(30)
    after = forward(obs)
    assert np.abs(after - before).max() > 1e-4
    np.testing.assert_allclose(after, model.predict(obs, deterministic=True)[0], atol=1e-5)


class OffsetQPolicy(DQNPolicy):
    """A DQN policy whose ``_predict`` is its own: the numpy copy cannot know what it does."""

    def _predict(self, observation: th.Tensor, deterministic: bool = True) -> th.Tensor:
        return (super()._predict(observation, deterministic) + 1) % 2


def _dict_env() -> gym.Env:
    inner = gym.make("CartPole-v1")
    space = gym.spaces.Dict({"state": inner.observation_space})
    return gym.wrappers.TransformObservation(inner, lambda obs: {"state": obs}, space)


@pytest.mark.parametrize(
    "make",
    [
        lambda: DQN("MlpPolicy", "CartPole-v1", policy_kwargs={"activation_fn": th.nn.GELU}),
        lambda: QRDQN("MlpPolicy", "CartPole-v1"),
        lambda: SAC("MlpPolicy", "Pendulum-v1", use_sde=True),
        lambda: DQN(OffsetQPolicy, "CartPole-v1"),
        lambda: PPO("MultiInputPolicy", _dict_env()),
    ],
    ids=["gelu", "qrdqn", "sde", "own_predict", "dict_obs"],
)
def test_other_policies_keep_the_torch_path(make: Callable[[], BaseAlgorithm]) -> None:
    model = make()
    assert NumpyMlpForward.of(model) is None
    venv = model.get_env()
    adapter = GuideAdapter(model, venv)
    obs = venv.reset()
    np.testing.assert_array_equal(adapter.act(obs), model.predict(obs, deterministic=True)[0])


def test_adapter_acts_as_the_guide_on_each_sub_env() -> None:
    venv = make_vec_env("CartPole-v1", n_envs=3, seed=0)
    guide = DQN("MlpPolicy", venv, seed=1)
    adapter = GuideAdapter(guide, venv)
    obs = venv.reset()
    np.testing.assert_array_equal(adapter.act(obs), guide.predict(obs, deterministic=True)[0])


def test_actions_are_new_arrays_for_every_batch_size() -> None:
    # The forward pass reuses its input buffers: what it returned must not change with later calls of other sizes.
    model = TD3("MlpPolicy", "Pendulum-v1", seed=1)
    forward = NumpyMlpForward.of(model)
    assert forward is not None
    obs = observations(model, n=8)
    first = forward(obs)
    kept = first.copy()
    for batch in (obs[:1], obs[::-1], obs[:3].tolist()):
        np.testing.assert_allclose(forward(batch), model.predict(np.asarray(batch), deterministic=True)[0], atol=1e-5)
    np.testing.assert_array_equal(first, kept)


@pytest.mark.parametrize("bias", [True, False])
def test_layers_without_activation_or_with_several_between_them(bias: bool) -> None:
    # SB3 puts one activation between linear layers; nested networks can hold none or several, and no bias.
    model = TD3("MlpPolicy", "Pendulum-v1", seed=1)
    th.manual_seed(0)
    network = th.nn.Sequential(
        th.nn.Tanh(), th.nn.Linear(3, 5, bias=bias), th.nn.Linear(5, 4), th.nn.ReLU(), th.nn.Tanh(), th.nn.Linear(4, 1)
    )
    forward = NumpyMlpForward(model.policy, list(network), lambda x: x)
    obs = observations(model, n=16)
    with th.no_grad():
        expected = model.policy.unscale_action(network(th.as_tensor(obs)).numpy())
    np.testing.assert_allclose(forward(obs), expected, atol=1e-5)
