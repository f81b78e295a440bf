"""The PyBullet Kuka grasping envs: registration, API checkers, seeding, rewards, the expert, SB3 integration."""

import hashlib
import os
import subprocess
import sys
import warnings

import pytest

pytest.importorskip("pybullet", reason='needs the "kuka" extra: pip install -e ".[kuka]"')

import gymnasium
import numpy as np
from gymnasium.utils.env_checker import check_env as gymnasium_check_env
from stable_baselines3 import DQN
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv

import sb3_jsrl  # noqa: F401  (registers the env ids)
from sb3_jsrl.common.guides import EnvMethodGuide, GuideAdapter
from sb3_jsrl.envs.kuka import KukaGraspEnv, KukaInstanceGraspEnv, expert, object_urdfs
from sb3_jsrl.envs.kuka import env as kuka_env
from sb3_jsrl.envs.kuka.assets import BROKEN_OBJECTS, asset, data_path
from sb3_jsrl.envs.kuka.bullet import connect
from sb3_jsrl.envs.kuka.meshes import COARSE_CELL, _read_obj, coarse_object_urdf, decimate
from sb3_jsrl.envs.kuka.scene import TRAY_FLOOR_Z

GRASP_ID = "sb3_jsrl/KukaGrasp-v0"
INSTANCE_ID = "sb3_jsrl/KukaInstanceGrasp-v0"


def run_expert(env: gymnasium.Env, seed: int) -> tuple[list[np.ndarray], float, bool, bool, dict]:
    """Roll the scripted expert for one episode; :return: observations, last reward, terminated, truncated, info."""
    observation, info = env.reset(seed=seed)
    observations = [observation]
    terminated = truncated = False
    reward = 0.0
    while not (terminated or truncated):
        observation, reward, terminated, truncated, info = env.step(env.unwrapped.expert_action())
        observations.append(observation)
    return observations, float(reward), terminated, truncated, info


def test_import_does_not_import_pybullet_and_prefix_make_works_quietly():
    # Fresh interpreters: the registry and sys.modules must not be warmed up by this test session.
    code = "import sys, sb3_jsrl; assert 'pybullet' not in sys.modules, 'import sb3_jsrl imported pybullet'"
    subprocess.run([sys.executable, "-c", code], check=True)
    code = (
        "import gymnasium, warnings\n"
        "warnings.simplefilter('ignore', DeprecationWarning)\n"
        "for env_id in ('sb3_jsrl:sb3_jsrl/KukaGrasp-v0', 'sb3_jsrl:sb3_jsrl/KukaInstanceGrasp-v1'):\n"
        "    for _ in range(2):\n"
        "        env = gymnasium.make(env_id)\n"
        "        observation, info = env.reset(seed=0)\n"
        "        env.close()\n"
        "    print(env_id, observation.shape)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    # Nothing but the prints: no pybullet build banner (stderr) and no argv[0]= line (stdout) at any creation.
    assert result.stdout.splitlines() == [
        "sb3_jsrl:sb3_jsrl/KukaGrasp-v0 (48, 48, 3)",
        "sb3_jsrl:sb3_jsrl/KukaInstanceGrasp-v1 (48, 48, 4)",
    ]
    assert result.stderr == ""


@pytest.mark.parametrize("env_id", [GRASP_ID, INSTANCE_ID])
@pytest.mark.parametrize("obs_type", ["image", "state"])
@pytest.mark.parametrize("action_type", ["continuous", "discrete"])
def test_checkers(env_id, obs_type, action_type):
    env = gymnasium.make(env_id, obs_type=obs_type, action_type=action_type, max_steps=4)
    # gymnasium's checker also resets twice with the same seed and compares the observations.
    gymnasium_check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)
    env.close()


def test_spaces_and_observations():
    env = gymnasium.make(INSTANCE_ID, image_size=32)
    assert env.observation_space == gymnasium.spaces.Box(0, 255, (32, 32, 4), np.uint8)
    assert env.action_space == gymnasium.spaces.Box(-1.0, 1.0, (5,), np.float32)
    observation, _ = env.reset(seed=3)
    mask = observation[:, :, 3]
    assert set(np.unique(mask)) <= {0, 255}
    assert (mask == 255).any(), "the target should be visible at the start of this seeded episode"
    env.close()

    state_env = gymnasium.make(INSTANCE_ID, obs_type="state", num_objects=3)
    observation, _ = state_env.reset(seed=3)
    assert observation.shape == (5 + 7 * 3 + 3,) and observation.dtype == np.float32
    target_one_hot = observation[-3:]
    assert target_one_hot.sum() == 1.0 and target_one_hot[state_env.unwrapped.target_index] == 1.0
    state_env.close()

    discrete = gymnasium.make(GRASP_ID, action_type="discrete")
    assert discrete.action_space == gymnasium.spaces.Discrete(9)
    discrete.close()


@pytest.mark.parametrize("version", [0, 1])
def test_same_seed_same_episode_across_envs_and_history(version):
    fresh = KukaInstanceGraspEnv(version=version)
    used = KukaInstanceGraspEnv(version=version)
    for seed in (1, 2):
        run_expert(used, seed)
    observations_fresh, *_ = run_expert(fresh, 5)
    poses_fresh = fresh._scene.object_poses()
    observations_used, *_ = run_expert(used, 5)
    poses_used = used._scene.object_poses()
    assert len(observations_fresh) == len(observations_used)
    for observation_fresh, observation_used in zip(observations_fresh, observations_used, strict=True):
        np.testing.assert_array_equal(observation_fresh, observation_used)
    np.testing.assert_array_equal(poses_fresh[0], poses_used[0])
    np.testing.assert_array_equal(poses_fresh[1], poses_used[1])
    other, _ = used.reset(seed=6)
    assert not np.array_equal(other, observations_fresh[0])
    fresh.close()
    used.close()


def _digest(observations: list[np.ndarray]) -> str:
    return hashlib.sha256(np.stack(observations).tobytes()).hexdigest()[:16]


@pytest.mark.parametrize(
    ("env_class", "digest"), [(KukaGraspEnv, "57999f1be375be71"), (KukaInstanceGraspEnv, "e5f3d11d9c6f5b3b")]
)
def test_v0_images_stay_what_they_were(env_class, digest):
    # v0 datasets replay only if v0 keeps its pixels: digest of an expert episode's images, as recorded on v0.
    env = env_class()
    observations, *_ = run_expert(env, seed=3)
    env.close()
    assert _digest(observations) == digest


def test_v1_deterministic_with_a_coarse_arm():
    new = KukaInstanceGraspEnv(version=1)
    observations, *outcome = run_expert(new, seed=4)
    fresh = KukaInstanceGraspEnv(version=1)
    observations_fresh, *outcome_fresh = run_expert(fresh, seed=4)
    assert outcome_fresh[:3] == outcome[:3]
    np.testing.assert_array_equal(np.stack(observations_fresh), np.stack(observations))
    new.close()
    fresh.close()
    vertices, _, triangles = decimate(asset("kuka_iiwa/meshes/link_3.obj"), COARSE_CELL)
    assert 0 < len(triangles) < 1938 / 2 and len(vertices) == triangles.max() + 1


def test_v1_composites_the_pixels_drawing_everything_gives():
    env = KukaInstanceGraspEnv(version=1)
    env.reset(seed=3)
    for _ in range(2):
        env.step(env.expert_action())
    scene = env._scene
    target = scene.object_uids[env.target_index]
    composite, composite_mask = scene.camera_image(48, env._view_matrix, env._projection_matrix)
    # Show the static bodies in the physics client with the background client's colours and draw it all there.
    for body in range(scene._background.getNumBodies()):
        for shape in scene._background.getVisualShapeData(body):
            scene.client.changeVisualShape(body, shape[1], rgbaColor=shape[7])
    scene._background = None
    direct, direct_mask = scene.camera_image(48, env._view_matrix, env._projection_matrix)
    np.testing.assert_array_equal(composite, direct)
    np.testing.assert_array_equal(composite_mask == target, direct_mask == target)
    assert (direct_mask == target).any()
    env.close()


def test_coarse_objects_keep_their_collision_mesh(tmp_path):
    urdf = object_urdfs("train")[17]
    coarse = coarse_object_urdf(urdf)
    assert coarse != urdf and coarse_object_urdf(urdf) == coarse  # made once
    client = connect()
    original_uid, coarse_uid = client.loadURDF(urdf), client.loadURDF(coarse)
    np.testing.assert_array_equal(client.getMeshData(original_uid)[1], client.getMeshData(coarse_uid)[1])
    assert client.getDynamicsInfo(original_uid, -1) == client.getDynamicsInfo(coarse_uid, -1)
    client.disconnect()
    original_triangles = len(decimate(urdf.replace(".urdf", ".obj"), 1e-9)[2])
    assert 0 < len(decimate(coarse.replace(".urdf", ".obj"), 1e-9)[2]) < original_triangles / 2
    # pybullet_data's object 168 has only NaN vertices: it is kept as it is.
    broken = asset("random_urdfs/168/168.urdf")
    assert coarse_object_urdf(broken) == broken
    # The OBJ reader: polygons are fanned into triangles; faces without normals give none.
    path = tmp_path / "quad.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1 4//1\n")
    vertices, normals, triangles = decimate(str(path), 1e-3)
    assert vertices[triangles].tolist() == [[[0, 0, 0], [1, 0, 0], [1, 1, 0]], [[0, 0, 0], [1, 1, 0], [0, 1, 0]]]
    assert normals.tolist() == [[0.0, 0.0, 1.0]] * 4
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n")
    assert decimate(str(path), 1e-3)[1] is None


def test_broken_objects_are_the_ones_with_nan_meshes():
    # v2 leaves out a fixed list: it must name exactly the installed objects that pybullet cannot draw or hold up.
    nan_meshes = [
        os.path.relpath(urdf, data_path())
        for split in ("train", "test")
        for urdf in object_urdfs(split)
        if not np.all(np.isfinite(_read_obj(urdf.replace(".urdf", ".obj"))[0]))
    ]
    assert tuple(nan_meshes) == BROKEN_OBJECTS


def test_v2_leaves_the_broken_object_out_and_v1_warns_about_it():
    v1 = KukaGraspEnv(version=1, obs_type="state")
    v2 = gymnasium.make("sb3_jsrl/KukaGrasp-v2", obs_type="state").unwrapped
    assert v2.version == 2 and len(v1._urdfs) == 900
    assert v2._urdfs == [urdf for urdf in v1._urdfs if urdf != asset(BROKEN_OBJECTS[0])]
    # Seed 476 puts the broken object in v1's tray: v1 keeps its scenes and says so.
    with pytest.warns(UserWarning, match="168.urdf has only NaN vertices"):
        v1.reset(seed=476)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        observation, _ = v2.reset(seed=476)
    positions, _ = v2._scene.object_poses()
    assert np.all(np.isfinite(observation)) and np.all(positions[:, 2] > TRAY_FLOOR_Z - 0.01), positions
    v1.close()
    v2.close()


@pytest.mark.parametrize("version", [0, 1])
def test_no_bodies_left_behind_and_fresh_scenes_change_nothing(monkeypatch, version):
    env = KukaGraspEnv(num_objects=3, max_steps=2, version=version)
    bodies = None
    for seed in range(kuka_env.SCENE_RESETS + 5):  # across one fresh scene
        env.reset(seed=seed)
        count = env._scene.client.getNumBodies()
        bodies = count if bodies is None else bodies
        assert count == bodies, f"reset {seed}: {count} bodies, {bodies} after the first reset"
        if version == 1:
            assert env._scene._background.getNumBodies() == 3  # plane, table, tray
    env.close()
    # A fresh scene every other reset: the episodes are those of a fresh env.
    monkeypatch.setattr(kuka_env, "SCENE_RESETS", 2)
    used, fresh = KukaGraspEnv(version=version), KukaGraspEnv(version=version)
    for seed in (1, 2, 3):
        run_expert(used, seed)
    assert _digest(run_expert(used, 8)[0]) == _digest(run_expert(fresh, 8)[0])
    used.close()
    fresh.close()


def test_discrete_expert_uses_the_env_action_table():
    position, goal = np.array([0.5, 0.0, 0.25]), np.array([0.6, 0.0, 0.25])
    assert expert.discrete_action(position, 0.0, goal, 0.0, 0.05, 0.4, kuka_env.DISCRETE_MOVES, kuka_env.GRASP_ACTION) == 0
    reordered = kuka_env.DISCRETE_MOVES[::-1]
    assert expert.discrete_action(position, 0.0, goal, 0.0, 0.05, 0.4, reordered, 11) == len(reordered) - 1
    assert expert.discrete_action(goal, 0.0, goal, 0.0, 0.05, 0.4, reordered, 11) == 11
    with pytest.raises(ValueError, match="no action"):
        expert.discrete_action(position, 0.0, goal, 0.0, 0.05, 0.4, kuka_env.DISCRETE_MOVES[2:], 8)


def test_scripted_lift_gets_reward_one_and_terminates():
    env = KukaGraspEnv()
    _, reward, terminated, truncated, info = run_expert(env, seed=0)
    assert (reward, terminated, truncated) == (1.0, True, False)
    assert info == {"is_success": True, "grasp_attempted": True, "object_lifted": True}
    env.close()


def test_grasp_in_the_air_gets_zero_and_terminates():
    env = KukaGraspEnv()
    _, reset_info = env.reset(seed=0)
    _, reward, terminated, truncated, info = env.step(np.array([0.0, 0.0, 1.0, 0.0, 1.0], dtype=np.float32))
    assert (reward, terminated, truncated) == (0.0, True, False)
    assert info == {"is_success": False, "grasp_attempted": True, "object_lifted": False}
    # Minari needs the same info keys from reset() and step().
    assert reset_info.keys() == info.keys()
    env.close()


def test_truncated_at_the_step_limit_without_a_grasp():
    env = KukaGraspEnv(max_steps=3, action_type="discrete")
    env.reset(seed=0)
    results = [env.step(4)[1:4] for _ in range(3)]  # +z three times: never grasps
    assert results == [(0.0, False, False), (0.0, False, False), (0.0, False, True)]
    env.close()


def test_instance_task_rewards_only_the_target():
    env = KukaInstanceGraspEnv()
    env.reset(seed=0)
    planned_target = env.target_index
    action = env.expert_action()  # the expert fixes its grasp on the current target here
    while action[4] <= 0.0:
        env.step(action)
        action = env.expert_action()
    # Same scene, same grasp, but the episode's target is now another object: lifting the planned one is not enough.
    env.target_index = (planned_target + 1) % env.num_objects
    _, reward, terminated, _, info = env.step(action)
    assert terminated and info["object_lifted"] and not info["is_success"] and reward == 0.0
    env.close()

    env = KukaInstanceGraspEnv()
    _, reward, terminated, _, info = run_expert(env, seed=0)
    assert terminated and info["is_success"] and reward == 1.0
    env.close()


@pytest.mark.parametrize("version", [0, 1])
@pytest.mark.parametrize("env_class", [KukaGraspEnv, KukaInstanceGraspEnv])
def test_expert_success_on_a_seeded_sample(env_class, version):
    # The benchmark measures >= 100 episodes; this sample only guards against a broken expert or physics.
    env = env_class(version=version)
    successes = sum(run_expert(env, seed)[1] for seed in range(100, 110))
    assert successes >= 7, f"expert succeeded in {successes}/10 seeded episodes"
    env.close()


def test_discrete_expert_grasps():
    env = KukaGraspEnv(action_type="discrete")
    successes = sum(run_expert(env, seed)[1] for seed in range(100, 105))
    assert successes >= 3, f"discrete expert succeeded in {successes}/5 seeded episodes"
    env.close()


def test_env_method_guide_through_subprocesses():
    # Subprocesses start with a fresh gymnasium registry: the module prefix makes them import sb3_jsrl first.
    venv = make_vec_env(f"sb3_jsrl:{GRASP_ID}", n_envs=2, seed=0, vec_env_cls=SubprocVecEnv)
    adapter = GuideAdapter(EnvMethodGuide("expert_action"), venv)
    observations = venv.reset()
    successes = 0
    for _ in range(8):
        actions = adapter.act(observations)
        assert actions.shape == (2, 5) and venv.action_space.contains(actions[0])
        observations, rewards, _, _ = venv.step(actions)
        successes += int(rewards.sum())
    assert successes >= 1
    venv.close()


def test_cnn_policy_takes_the_four_channel_image():
    env = KukaInstanceGraspEnv(action_type="discrete", image_size=36, max_steps=3)
    model = DQN("CnnPolicy", env, buffer_size=64, learning_starts=8, batch_size=4, train_freq=4, seed=0)
    model.learn(16)
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert env.action_space.contains(int(action))
    env.close()


def test_render_options_and_validation():
    env = KukaGraspEnv(render_mode="rgb_array", object_split="test", num_objects=2, camera_random=1.0, max_steps=3)
    gymnasium_check_env(env)  # with its render checks this time
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (256, 256, 3) and frame.dtype == np.uint8
    env.close()
    env.close()  # idempotent
    assert len(object_urdfs("train")) == 900 and len(object_urdfs("test")) == 100
    assert not set(object_urdfs("train")) & set(object_urdfs("test"))
    for kwargs in (
        {"obs_type": "pixels"},
        {"action_type": "box"},
        {"image_size": 8},
        {"num_objects": 0},
        {"camera_random": 2.0},
        {"object_split": "val"},
        {"render_mode": "human"},
        {"max_steps": 0},
        {"version": 3},
        {"version": True},
    ):
        with pytest.raises(ValueError):
            KukaGraspEnv(**kwargs)
    env = KukaGraspEnv(action_type="discrete")
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.expert_action()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="integer in"):
        env.step(9)
    env.close()
