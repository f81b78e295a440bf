"""IQL: the losses against hand-computed values, the target update, save/load, offline and online training, the errors,
IQL beating BC on mixed-quality data, and JSRL with an IQL guide and an IQL learner."""

import math

import pytest

pytest.importorskip("minari", reason='needs the "data" extra: pip install -e ".[data]"')

import gymnasium as gym
import minari
import numpy as np
import torch as th
from bc_support import expert_dataset, register_toy_env
from stable_baselines3.common.logger import configure
from stable_baselines3.common.monitor import Monitor
from zoo_support import train_in_zoo

from sb3_jsrl import JSRLCallback
from sb3_jsrl.bc import train_bc
from sb3_jsrl.cli import main
from sb3_jsrl.common.evaluation import evaluate_guide
from sb3_jsrl.data import collect_dataset
from sb3_jsrl.data.offline import OfflineMixedDictReplayBuffer, OfflineMixedReplayBuffer
from sb3_jsrl.envs.known_expert import KnownExpertEnv
from sb3_jsrl.iql import IQL, advantage_weights, expectile_loss

# Runs here that end before the callback's first evaluation do so on purpose: they test the roll-in, not the
# curriculum (tests/test_callback_reliability.py checks the warning itself).

TINY = {"net_arch": [16]}


def tiny_iql(env: gym.Env, **kwargs) -> IQL:
    return IQL("MlpPolicy", env, policy_kwargs=TINY, batch_size=32, seed=0, **kwargs)


def test_expectile_loss_matches_hand_computed_values():
    u = th.tensor([-2.0, 1.0, 0.5, 0.0])
    # weights |0.7 - 1(u < 0)| = 0.3, 0.7, 0.7, 0.7
    assert expectile_loss(u, 0.7).item() == pytest.approx((0.3 * 4.0 + 0.7 * 1.0 + 0.7 * 0.25 + 0.0) / 4)
    assert expectile_loss(u, 0.9).item() == pytest.approx((0.1 * 4.0 + 0.9 * 1.0 + 0.9 * 0.25) / 4)
    # tau = 0.5 is half the mean squared error
    assert expectile_loss(u, 0.5).item() == pytest.approx(0.5 * (4.0 + 1.0 + 0.25) / 4)


def test_advantage_weights_match_hand_computed_values_and_are_clipped_at_100():
    weights = advantage_weights(th.tensor([0.0, 1.0, -1.0, 10.0]), 3.0)
    np.testing.assert_allclose(weights.numpy(), [1.0, math.exp(3.0), math.exp(-3.0), 100.0], rtol=1e-6)
    np.testing.assert_allclose(advantage_weights(th.tensor([5.0, -5.0]), 0.0).numpy(), [1.0, 1.0])


def test_one_update_moves_the_target_q_networks_by_tau_towards_the_q_networks():
    expert_dataset("test/box-v0", n_episodes=5)
    model = tiny_iql(KnownExpertEnv(), tau=0.1)
    # Make the target differ from the Q networks, so the update has something to average.
    with th.no_grad():
        for parameter in model.critic_target.parameters():
            parameter.add_(1.0)
    target_before = [parameter.clone() for parameter in model.critic_target.parameters()]
    value_before = [parameter.clone() for parameter in model.value_net.parameters()]
    model.learn_offline("test/box-v0", gradient_steps=1)
    for before, target, online in zip(target_before, model.critic_target.parameters(), model.critic.parameters(), strict=True):
        th.testing.assert_close(target, 0.9 * before + 0.1 * online)
    # The value network has no target copy and did take a step.
    assert any(not th.equal(a, b) for a, b in zip(value_before, model.value_net.parameters(), strict=True))


def test_save_and_load_give_identical_actions_and_keep_the_observation_statistics(tmp_path):
    expert_dataset("test/box-v0", n_episodes=5)
    model = tiny_iql(KnownExpertEnv())
    model.learn_offline("test/box-v0", gradient_steps=20)
    assert bool(model.policy.obs_normalizer.fitted)
    model.save(tmp_path / "iql")
    loaded = IQL.load(tmp_path / "iql")
    observations = np.random.default_rng(0).uniform(-1, 1, size=(50, 4)).astype(np.float32)
    np.testing.assert_array_equal(
        loaded.predict(observations, deterministic=True)[0], model.predict(observations, deterministic=True)[0]
    )
    th.testing.assert_close(loaded.policy.obs_normalizer.mean_0, model.policy.obs_normalizer.mean_0)
    assert loaded.expectile == 0.7 and loaded.temperature == 3.0


def test_a_learner_with_offline_data_saves_without_it_and_loads_without_the_dataset(tmp_path, monkeypatch):
    expert_dataset("test/box-v0", n_episodes=5)
    model = tiny_iql(KnownExpertEnv(), offline_dataset="test/box-v0", offline_fraction=0.5)
    assert isinstance(model.replay_buffer, OfflineMixedReplayBuffer) and model.replay_buffer.offline_fraction == 0.5
    # The statistics come from the offline dataset the learner mixes in.
    assert bool(model.policy.obs_normalizer.fitted)
    model.save(tmp_path / "learner")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "elsewhere"))
    loaded = IQL.load(tmp_path / "learner", env=KnownExpertEnv())
    assert type(loaded.replay_buffer).__name__ == "ReplayBuffer" and loaded.offline_dataset_id == "test/box-v0"


def test_learn_offline_logs_under_train_and_decays_the_actor_learning_rate_along_a_cosine(tmp_path):
    expert_dataset("test/box-v0", n_episodes=5)
    model = tiny_iql(KnownExpertEnv(), learning_rate=1e-3, learning_starts=10)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn_offline("test/box-v0", gradient_steps=10, log_interval=5, progress_bar=True)
    header = (tmp_path / "progress.csv").read_text().splitlines()[0].split(",")
    for key in ("train/q_loss", "train/value_loss", "train/actor_loss", "train/advantage_weight", "train/actor_learning_rate"):
        assert key in header
    # The last of the 10 steps ran at 1e-3 * (1 + cos(pi * 9 / 10)) / 2; the Q and value rates stay.
    assert model.actor.optimizer.param_groups[0]["lr"] == pytest.approx(1e-3 * 0.5 * (1 + math.cos(math.pi * 0.9)))
    assert model.critic.optimizer.param_groups[0]["lr"] == pytest.approx(1e-3)
    # Online training returns to the model's schedule, with the dataset mixed into every batch (the paper's fine-tuning).
    assert isinstance(model.replay_buffer, OfflineMixedReplayBuffer) and model.replay_buffer.offline_fraction == 0.25
    model.learn(40)
    assert model.actor.optimizer.param_groups[0]["lr"] == pytest.approx(1e-3)
    assert model.num_timesteps == 40


@pytest.mark.parametrize("observation_type", ["dict", "image"])
def test_dict_and_image_observations_train_offline_and_online(observation_type):
    expert_dataset(f"test/{observation_type}-v0", observation_type=observation_type, n_episodes=3)
    policy = "MultiInputPolicy" if observation_type == "dict" else "CnnPolicy"
    kwargs = (
        {"net_arch": [16]}
        if observation_type == "dict"
        else {"net_arch": [16], "features_extractor_kwargs": {"features_dim": 16}}
    )
    env = KnownExpertEnv(observation_type=observation_type)
    model = IQL(
        policy,
        env,
        policy_kwargs=kwargs,
        batch_size=16,
        buffer_size=200,
        learning_starts=10,
        offline_dataset=f"test/{observation_type}-v0",
        seed=0,
    )
    model.learn_offline(gradient_steps=3)
    model.learn(30)
    action, _ = model.predict(env.observation_space.sample(), deterministic=True)
    assert action.shape == (2,) and np.all(np.abs(action) <= 2.0)
    if observation_type == "dict":
        assert isinstance(model.replay_buffer, OfflineMixedDictReplayBuffer)
        assert model.policy.obs_normalizer.keys == ["head", "tail"]
    else:
        assert model.policy.obs_normalizer.keys == []  # images are divided by 255, not standardised


def test_errors_say_what_is_wrong():
    expert_dataset("test/box-v0", n_episodes=2)
    model = tiny_iql(KnownExpertEnv())
    with pytest.raises(ValueError, match="learn_offline needs a dataset"):
        model.learn_offline(gradient_steps=5)
    with pytest.raises(ValueError, match="No Minari dataset 'test/none-v0'"):
        model.learn_offline("test/none-v0", gradient_steps=5)
    with pytest.raises(ValueError, match="gradient_steps must be a positive whole number"):
        model.learn_offline("test/box-v0", gradient_steps=0)
    expert_dataset("test/dict-v0", observation_type="dict", n_episodes=2)
    with pytest.raises(ValueError, match="observation_space"):
        model.learn_offline("test/dict-v0", gradient_steps=5)
    with pytest.raises(TypeError, match="IQL supports Box action spaces"):
        tiny_iql(KnownExpertEnv(action_type="discrete"))
    with pytest.raises(ValueError, match="expectile must be in"):
        tiny_iql(KnownExpertEnv(), expectile=1.0)
    with pytest.raises(ValueError, match="temperature must be"):
        tiny_iql(KnownExpertEnv(), temperature=-1.0)
    with pytest.raises(ValueError, match="not both"):
        tiny_iql(KnownExpertEnv(), offline_dataset="test/box-v0", replay_buffer_class=OfflineMixedReplayBuffer)
    with pytest.raises(ValueError, match="offline_fraction must be in"):
        tiny_iql(KnownExpertEnv(), offline_dataset="test/box-v0", offline_fraction=1.0)
    unbounded = gym.make("MountainCarContinuous-v0")
    unbounded.action_space = gym.spaces.Box(-np.inf, np.inf, (1,))
    with pytest.raises(ValueError, match="finite action bounds"):
        tiny_iql(unbounded)


def test_an_empty_dataset_is_refused():
    env = KnownExpertEnv()
    dataset = expert_dataset("test/box-v0", n_episodes=2)
    empty = minari.create_dataset_from_buffers("test/empty-v0", [], env=env, observation_space=dataset.observation_space,
                                               action_space=dataset.action_space)  # fmt: skip
    with pytest.raises(ValueError, match="is empty"):
        tiny_iql(env).learn_offline(empty, gradient_steps=5)


class _BadPolicy:
    """The mixed dataset's bad half: uniformly random actions (seeded)."""

    def __init__(self) -> None:
        self.rng = np.random.default_rng(1)

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        return self.rng.uniform(-2.0, 2.0, size=(len(observations), 2)).astype(np.float32)


def mixed_quality_dataset() -> minari.MinariDataset:
    good = collect_dataset(KnownExpertEnv(), "expert", 20, "test/good-v0", seed=0, progress_bar=False)
    bad = collect_dataset(KnownExpertEnv(), _BadPolicy(), 20, "test/bad-v0", seed=100, progress_bar=False)
    return minari.combine_datasets([good, bad], "test/mixed-v0")


def mean_return(policy, n_episodes: int = 20) -> float:
    env = Monitor(KnownExpertEnv())
    env.reset(seed=123)
    returns, _ = evaluate_guide(policy, env, n_eval_episodes=n_episodes, return_episode_rewards=True)
    return float(np.mean(returns))


@pytest.mark.slow
def test_iql_clearly_beats_bc_on_mixed_quality_data():
    """Half the episodes come from the expert (return 0), half from uniformly random actions: BC regresses towards
    the mean of both (about half the expert's action), IQL weights the expert's transitions by exp(3 * advantage).
    Measured with these seeds: BC -7.7, IQL -0.5 (about 15 s of CPU)."""
    dataset = mixed_quality_dataset()
    assert dataset.total_episodes == 40
    bc = train_bc(dataset, net_arch=[32, 32], seed=0, n_epochs=10)
    iql = IQL(
        "MlpPolicy",
        KnownExpertEnv(),
        gamma=0.5,
        learning_rate=1e-3,
        batch_size=64,
        policy_kwargs={"net_arch": [32, 32]},
        seed=0,
    )
    iql.learn_offline(dataset, gradient_steps=600)
    bc_return, iql_return = mean_return(bc), mean_return(iql)
    # IQL's squared action error is under a quarter of BC's.
    assert bc_return < -4.0 and iql_return > 0.25 * bc_return, (iql_return, bc_return)


def test_jsrl_with_an_iql_guide_and_an_iql_learner_end_to_end():
    expert_dataset("test/box-v0", n_episodes=10)
    guide = tiny_iql(KnownExpertEnv())
    guide.learn_offline("test/box-v0", gradient_steps=50)
    learner = tiny_iql(
        Monitor(KnownExpertEnv()), offline_dataset="test/box-v0", offline_fraction=0.25, learning_starts=20, buffer_size=500
    )
    callback = JSRLCallback(guide=guide, eval_env=KnownExpertEnv(), horizons=[4])
    learner.learn(100, callback=callback)
    observations = learner.replay_buffer.observations[:100, 0]
    stored = learner.replay_buffer.actions[:100, 0]
    guide_steps = np.arange(100) % 10 < 4
    # Guide steps hold the guide's deterministic action, scaled to [-1, 1] as SB3 stores it.
    np.testing.assert_allclose(
        stored[guide_steps], guide.predict(observations[guide_steps], deterministic=True)[0] / 2.0, atol=1e-6
    )
    assert learner.replay_buffer.offline_buffer.size() == 100 and learner._n_updates > 0


def test_cli_iql_trains_saves_and_evaluates(tmp_path, capsys):
    env_id = register_toy_env()
    collect_dataset(env_id, "expert", 5, "test/cli-v0", seed=0, progress_bar=False)
    out = tmp_path / "iql_guide.zip"
    arguments = ["iql", "--dataset", "test/cli-v0", "--out", str(out), "--gradient-steps", "20", "--net-arch", "16"]
    assert main([*arguments, "--eval-env", env_id, "--eval-episodes", "2", "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "20 gradient steps" in printed and "q loss" in printed and "2 episodes: return" in printed
    assert IQL.load(out).policy.actor.latent_pi[0].out_features == 16
    assert main(["iql", "--dataset", "test/none-v0", "--out", str(out)]) == 2
    assert "No Minari dataset 'test/none-v0'" in capsys.readouterr().err


ZOO_CONFIG = """
MountainCarContinuous-v0:
  n_timesteps: 300
  policy: 'MlpPolicy'
  buffer_size: 1000
  batch_size: 32
  learning_starts: 100
  expectile: 0.7
  temperature: 3.0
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
def test_jsrl_zoo_trains_an_iql_jsrl_learner(tmp_path):
    model = IQL.load(train_in_zoo(tmp_path, "iql_jsrl", "MountainCarContinuous-v0", ZOO_CONFIG))
    assert model.num_timesteps == 300 and model.jsrl_state["strategy"] == "curriculum"


def test_iql_guide_files_load_by_spec_without_unpickling_and_act_as_saved(tmp_path):
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_jsrl import load_guide

    venv = make_vec_env(KnownExpertEnv)
    model = IQL("MlpPolicy", venv, policy_kwargs={"net_arch": [8]}, seed=0)
    model.save(tmp_path / "guide.zip")
    guide = load_guide(f"iql:{tmp_path / 'guide.zip'}", venv=venv)
    observations = np.stack([venv.observation_space.sample() for _ in range(5)])
    np.testing.assert_array_equal(
        guide.predict(observations, deterministic=True)[0], model.predict(observations, deterministic=True)[0]
    )
    with pytest.raises(ValueError, match="trusted=True"):
        load_guide(f"iql:{tmp_path / 'guide.zip'}")  # no env to take the spaces from
