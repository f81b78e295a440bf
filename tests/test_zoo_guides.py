"""Guide spec strings, the scripted guides, and the zoo glue that runs in-process (no subprocesses here)."""

import pytest

pytest.importorskip("minari", reason='needs the "data" extra: pip install -e ".[data]"')
pytest.importorskip("rl_zoo3", reason='needs the "zoo" extra: pip install -e ".[zoo]"')

import gymnasium as gym
import numpy as np
from bc_support import expert_dataset
from stable_baselines3 import DQN, SAC
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnvWrapper, VecFrameStack, VecNormalize

from sb3_jsrl import EnvMethodGuide, JSRLVecEnvWrapper
from sb3_jsrl.bc import BCGuide, train_bc
from sb3_jsrl.common import guide_specs
from sb3_jsrl.common.guide_specs import load_guide, register_guide, registered_guides
from sb3_jsrl.envs.combination_lock import CombinationLockGuide, lock_combination
from sb3_jsrl.guides import MountainCarEnergyGuide
from sb3_jsrl.zoo import JSRL_ALGOS, default_config, mirror_vec_env
from sb3_jsrl.zoo.algorithms import config_envs
from sb3_jsrl.zoo.cli import with_default_config

LOCK_ID = "sb3_jsrl/CombinationLock-v0"


def lock_venv(n_envs: int = 2, combination_seed: int = 3) -> DummyVecEnv:
    env_kwargs = {"horizon": 6, "n_actions": 4, "combination_seed": combination_seed}
    return make_vec_env(LOCK_ID, n_envs=n_envs, env_kwargs=env_kwargs)


def test_named_guides_and_their_kwargs():
    assert {"combination_lock", "kuka_expert", "mountain_car"} <= set(registered_guides())
    guide = load_guide("mountain_car?power=0.5")
    assert isinstance(guide, MountainCarEnergyGuide) and guide.power == 0.5
    kuka = load_guide("kuka_expert")
    assert isinstance(kuka, EnvMethodGuide) and kuka.method_name == "expert_action"


@pytest.mark.parametrize(
    "spec, message",
    [
        ("no_such_guide", "registered guides are"),
        ("mountain_car?power", "key=value"),
        ("mountain_car?speed=1", "does not fit guide 'mountain_car'"),
        ("mountain_car?power=1&power=0.5", "twice"),
        ("FOO:model.zip", "neither a registered guide kind"),
        ("SAC:", "names no file"),
        ("", "must not be empty"),
    ],
)
def test_bad_specs_raise_value_errors_that_say_why(spec, message):
    with pytest.raises(ValueError, match=message) as error:
        load_guide(spec)
    if spec == "no_such_guide":
        assert all(name in str(error.value) for name in ("combination_lock", "kuka_expert", "mountain_car"))


def test_combination_lock_guide_reads_the_env_it_acts_in():
    venv = lock_venv()
    guide = load_guide("combination_lock?epsilon=0.0&seed=1", venv=venv)
    assert isinstance(guide, CombinationLockGuide) and guide.epsilon == 0.0
    np.testing.assert_array_equal(guide.combination, lock_combination(6, 4, 3))
    # Through the wrapper, a spec string is all it takes: the noiseless guide opens every lock.
    wrapped = JSRLVecEnvWrapper(venv, "combination_lock", horizon=6)
    wrapped.reset()
    for _ in range(6):
        _, rewards, dones, _ = wrapped.step(np.zeros(2, dtype=np.int64))
    assert dones.all() and (rewards == 1.0).all()
    with pytest.raises(ValueError, match="no env was given"):
        load_guide("combination_lock")
    mixed = DummyVecEnv(
        [lambda: gym.make(LOCK_ID, horizon=6, combination_seed=0), lambda: gym.make(LOCK_ID, horizon=6, combination_seed=1)]
    )
    with pytest.raises(ValueError, match="different ones"):
        load_guide("combination_lock", venv=mixed)


def test_saved_model_paths_resolve_against_the_working_directory_or_base_dir(tmp_path, monkeypatch):
    (tmp_path / "guides").mkdir()
    SAC("MlpPolicy", "Pendulum-v1", policy_kwargs={"net_arch": [8]}, buffer_size=1000).save(tmp_path / "guides" / "pendulum")
    monkeypatch.chdir(tmp_path)
    venv = DummyVecEnv([lambda: gym.make("Pendulum-v1")])
    guide = load_guide("SAC:guides/pendulum.zip", venv=venv)
    assert isinstance(guide, SAC)
    # Only predicts: the saved buffer size is not allocated again.
    assert guide.replay_buffer is not None and guide.replay_buffer.buffer_size == 1
    assert isinstance(load_guide("sac:pendulum.zip", base_dir=str(tmp_path / "guides"), venv=venv), SAC)
    monkeypatch.chdir(tmp_path / "guides")
    with pytest.raises(FileNotFoundError, match="current working directory"):
        load_guide("SAC:guides/pendulum.zip")


def test_register_guide(monkeypatch):
    monkeypatch.setattr(guide_specs, "_NAMED", dict(guide_specs._NAMED))
    register_guide("always_one", lambda venv, value=1: (lambda observations: np.full(len(observations), value)))
    venv = lock_venv()
    guide = load_guide("always_one?value=2", venv=venv)
    assert guide(np.zeros((3, 7))).tolist() == [2, 2, 2]
    with pytest.raises(ValueError, match="registered already"):
        register_guide("always_one", lambda venv: None)
    with pytest.raises(ValueError, match="without any of"):
        register_guide("bad:name", lambda venv: None)


def test_mountain_car_energy_guide_reaches_the_goal():
    env = gym.make("MountainCarContinuous-v0")
    guide = MountainCarEnergyGuide()
    observation, _ = env.reset(seed=0)
    episode_return, terminated, truncated = 0.0, False, False
    while not (terminated or truncated):
        observation, reward, terminated, truncated, _ = env.step(guide(observation[None])[0])
        episode_return += float(reward)
    assert terminated and episode_return > 85.0
    with pytest.raises(ValueError, match="power"):
        MountainCarEnergyGuide(power=1.5)


def test_mirror_vec_env_copies_the_training_stack():
    training = VecFrameStack(VecNormalize(JSRLVecEnvWrapper(make_vec_env("Pendulum-v1"), "mountain_car?power=1")), 2)
    mirrored = mirror_vec_env(training, make_vec_env("Pendulum-v1"), MountainCarEnergyGuide())
    assert isinstance(mirrored, VecFrameStack) and mirrored.stacked_obs.n_stack == 2
    normalize = mirrored.venv
    assert isinstance(normalize, VecNormalize) and not normalize.training and not normalize.norm_reward
    assert isinstance(normalize.venv, JSRLVecEnvWrapper) and normalize.venv.horizon == 0
    assert mirrored.observation_space == training.observation_space

    class UnknownWrapper(VecEnvWrapper):
        def reset(self):
            return self.venv.reset()

        def step_wait(self):
            return self.venv.step_wait()

    with pytest.raises(ValueError, match="UnknownWrapper"):
        mirror_vec_env(UnknownWrapper(make_vec_env("Pendulum-v1")), make_vec_env("Pendulum-v1"), MountainCarEnergyGuide())


def test_packaged_configs_and_default_conf_file():
    for algo in JSRL_ALGOS:
        assert default_config(algo).is_file(), algo
    argv = ["--algo", "sac_jsrl", "--env", "MountainCarContinuous-v0"]
    assert with_default_config(argv) == [*argv, "--conf-file", str(default_config("sac_jsrl"))]
    own = ["--algo", "sac_jsrl", "-conf", "mine.yml"]
    assert with_default_config(own) == own
    assert with_default_config(["--algo", "sac"]) == ["--algo", "sac"]
    with pytest.raises(ValueError, match="not a JSRL algorithm"):
        default_config("sac")


@pytest.mark.parametrize("algo", ["sac_jsrl", "tqc_jsrl", "qtopt_jsrl"])
def test_the_kuka_configs_cover_every_registered_kuka_version(algo):
    kuka_ids = sorted(env_id for env_id in gym.registry if env_id.startswith("sb3_jsrl/Kuka"))
    assert len(kuka_ids) == 6
    assert set(kuka_ids) <= set(config_envs(default_config(algo)))


def test_saved_dqn_guide_is_a_predicting_guide(tmp_path):
    venv = lock_venv(n_envs=1)
    DQN("MlpPolicy", venv, policy_kwargs={"net_arch": [8]}, buffer_size=100).save(tmp_path / "lock_guide.zip")
    wrapped = JSRLVecEnvWrapper(venv, f"DQN:{tmp_path / 'lock_guide.zip'}", horizon=3)
    reference = DQN.load(tmp_path / "lock_guide.zip")
    observations = wrapped.reset()
    for _ in range(3):
        expected, _ = reference.predict(observations, deterministic=True)
        # The learner's action differs from the guide's: the executed one must be the guide's.
        observations, _, _, infos = wrapped.step((expected + 1) % 4)
        assert infos[0]["guide_acted"] and infos[0]["executed_action"] == expected[0]


def test_bc_guide_files_load_by_spec(tmp_path, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "datasets"))
    dataset = expert_dataset("test_zoo/known-expert-v0", n_episodes=5)
    train_bc(dataset, net_arch=[8], n_epochs=1, min_epoch_steps=1).save(tmp_path / "guide.pt")
    monkeypatch.chdir(tmp_path)
    guide = load_guide("bc:guide.pt")
    assert isinstance(guide, BCGuide)
    observations = np.stack([dataset.observation_space.sample() for _ in range(3)])
    actions, _ = guide.predict(observations, deterministic=True)
    assert actions.shape == (3, *dataset.action_space.shape)
