"""The gymnasium grasping environments: Kuka iiwa over a tray of random objects, images in, Cartesian moves out."""

import warnings
from dataclasses import dataclass, replace
from typing import Any, ClassVar, Literal

import gymnasium
import numpy as np
from gymnasium import spaces

from sb3_jsrl.envs.kuka import expert
from sb3_jsrl.envs.kuka.assets import BROKEN_OBJECTS, ObjectSplit, asset, object_urdfs
from sb3_jsrl.envs.kuka.robot import OPEN_FINGER_ANGLE
from sb3_jsrl.envs.kuka.scene import KukaScene

ObsType = Literal["image", "state"]
ActionType = Literal["continuous", "discrete"]

# Physics budget per env step, retuned from the reference (80 sub-steps per action, 1000 per grasp, ~2500 per reset)
# together with the expert; benchmarks/kuka_speed.py measures the resulting speed and expert success.
TIME_STEP = 1.0 / 120.0
ACTION_REPEAT = 6
SETTLE_TIME_STEP = 1.0 / 60.0
CLOSE_STEPS = 8
LIFT_STEPS = 20
# pybullet frees little of what loadURDF allocates when the body is removed (~45 kB per object): a fresh scene
# every this many resets bounds the memory. A fresh scene gives the same episodes as a used one (see clear()).
SCENE_RESETS = 100


@dataclass(frozen=True)
class KukaVersion:
    """
    What differs between the registered versions of the envs (``-v0``, ``-v1``, ``-v2``). A version, once registered,
    never changes: datasets collected on it stay valid. docs/kuka.md gives the measured effect of each field.

    :param solver_iterations: constraint solver iterations per physics step
    :param settle_steps: physics steps (of ``SETTLE_TIME_STEP``) that let the objects come to rest at reset
    :param coarse_arm: draw the arm with coarse meshes (same motion, slightly different pixels)
    :param draw_plane: draw the ground plane below the table
    :param coarse_objects: draw the objects with coarse meshes (same collision meshes, slightly different pixels)
    :param static_background: draw the plane, table and tray once per camera and the moving bodies over them
        (the same pixels as drawing everything at every step)
    :param skip_broken_objects: leave ``BROKEN_OBJECTS`` (pybullet_data's ``random_urdfs/168``) out of the object pool;
        the versions that keep them give the same scenes for a seed as ever
    """

    solver_iterations: int
    settle_steps: int
    coarse_arm: bool
    draw_plane: bool
    coarse_objects: bool = False
    static_background: bool = False
    skip_broken_objects: bool = False


_CHEAPER_IMAGES = KukaVersion(
    solver_iterations=10, settle_steps=20, coarse_arm=True, draw_plane=False, coarse_objects=True, static_background=True
)
VERSIONS: dict[int, KukaVersion] = {
    0: KukaVersion(solver_iterations=10, settle_steps=20, coarse_arm=False, draw_plane=True),
    1: _CHEAPER_IMAGES,
    2: replace(_CHEAPER_IMAGES, skip_broken_objects=True),
}

# Cartesian limits of the end effector (m), its start pose and the per-step move sizes.
WORKSPACE_LOW = np.array([0.42, -0.16, 0.09])
WORKSPACE_HIGH = np.array([0.75, 0.18, 0.35])
START_POSITION = np.array([0.585, 0.01, 0.25])
MAX_MOVE = 0.05
MAX_YAW = np.pi / 8.0
LIFT_Z = 0.35
# An object counts as lifted when its base is this high: ~15 cm above where objects rest, above the tray's rim.
LIFTED_Z = 0.0
# The expert closes the fingers with the end effector here (finger tips ~1 cm above the tray floor).
GRASP_Z = 0.095

# Reference camera (pybullet_envs KukaDiverseObjectEnv), randomised by up to +-3 deg (yaw, pitch), +-2 deg (fov).
_CAMERA_TARGET = [0.23, 0.2, 0.54]
_CAMERA_DISTANCE = 1.0
_CAMERA_YAW, _CAMERA_PITCH, _CAMERA_FOV = 245.0, -56.0, 20.0
RENDER_SIZE = 256

# Discrete actions: one move along one axis, or the grasp.
DISCRETE_MOVES = np.array(
    [
        [1, 0, 0, 0],
        [-1, 0, 0, 0],
        [0, 1, 0, 0],
        [0, -1, 0, 0],
        [0, 0, 1, 0],
        [0, 0, -1, 0],
        [0, 0, 0, 1],
        [0, 0, 0, -1],
    ],
    dtype=np.float64,
)
GRASP_ACTION = len(DISCRETE_MOVES)


class KukaGraspEnv(gymnasium.Env):
    """
    Indiscriminate grasping (JSRL paper, Uchendu et al. 2023, after QT-Opt): a Kuka iiwa over a tray of random
    objects from ``pybullet_data``; reward 1 when a grasp lifts any object. Each env has its own PyBullet client.

    Actions (continuous): ``(dx, dy, dz, dyaw, grasp)`` in [-1, 1], scaled to at most ``MAX_MOVE`` m and
    ``MAX_YAW`` rad per step. The move is executed, then ``grasp > 0`` closes the fingers, lifts, and ends the
    episode (``terminated``) with reward 1 if an object (instance task: the target) is above ``LIFTED_Z``.
    Otherwise the episode goes on until ``max_steps`` (``truncated``). Discrete actions: 0/1 +-x, 2/3 +-y,
    4/5 +-z, 6/7 +-yaw (full-size moves), 8 grasp.

    Observations: ``"image"`` gives the reference camera's uint8 RGB image, channel-last; ``"state"`` a float32
    vector (end-effector position, sin/cos of the gripper yaw, then each object's position and quaternion).

    :param obs_type: ``"image"`` or ``"state"``
    :param action_type: ``"continuous"`` (Box) or ``"discrete"`` (for DQN / QR-DQN)
    :param image_size: width and height of the image observation in pixels (at least 16)
    :param num_objects: objects in the tray (at least 1)
    :param object_split: ``"train"`` (900 objects) or ``"test"`` (100 held-out objects)
    :param camera_random: in [0, 1]: how much the camera's yaw, pitch and field of view vary per episode
    :param max_steps: steps before the episode is truncated
    :param render_mode: ``None`` or ``"rgb_array"`` (a ``RENDER_SIZE`` square RGB view from the observation camera)
    :param version: a key of ``VERSIONS``: 0 (``KukaGrasp-v0``, the default), 1 (``KukaGrasp-v1``: the same task
        and physics with cheaper images) or 2 (``KukaGrasp-v2``: v1 without the object whose mesh has only NaN vertices)
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}  # noqa: RUF012 (gymnasium's own convention)
    # The instance task (subclass) rewards only the sampled target and shows it to the policy.
    instance_task: ClassVar[bool] = False

    def __init__(
        self,
        obs_type: ObsType = "image",
        action_type: ActionType = "continuous",
        image_size: int = 48,
        num_objects: int = 5,
        object_split: ObjectSplit = "train",
        camera_random: float = 0.0,
        max_steps: int = 15,
        render_mode: str | None = None,
        version: int = 0,
    ) -> None:
        if obs_type not in ("image", "state"):
            raise ValueError(f"obs_type must be 'image' or 'state', got {obs_type!r}")
        if action_type not in ("continuous", "discrete"):
            raise ValueError(f"action_type must be 'continuous' or 'discrete', got {action_type!r}")
        for name, value, low in (("image_size", image_size, 16), ("num_objects", num_objects, 1), ("max_steps", max_steps, 1)):
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < low:
                raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
        if not 0.0 <= camera_random <= 1.0:
            raise ValueError(f"camera_random must be in [0, 1], got {camera_random!r}")
        if isinstance(version, bool) or version not in VERSIONS:
            raise ValueError(f"version must be one of {sorted(VERSIONS)}, got {version!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.obs_type = obs_type
        self.action_type = action_type
        self.image_size = int(image_size)
        self.num_objects = int(num_objects)
        self.object_split = object_split
        self.camera_random = float(camera_random)
        self.max_steps = int(max_steps)
        self.render_mode = render_mode
        self.version = int(version)
        self._settings = VERSIONS[self.version]
        self._broken_urdfs = {asset(path) for path in BROKEN_OBJECTS}
        urdfs = object_urdfs(object_split)
        self._urdfs = (
            [urdf for urdf in urdfs if urdf not in self._broken_urdfs] if self._settings.skip_broken_objects else urdfs
        )
        if self.num_objects > len(self._urdfs):
            raise ValueError(
                f"num_objects must be at most {len(self._urdfs)} for the {object_split!r} split, got {num_objects}"
            )

        if action_type == "continuous":
            self.action_space: spaces.Space = spaces.Box(-1.0, 1.0, shape=(5,), dtype=np.float32)
        else:
            self.action_space = spaces.Discrete(GRASP_ACTION + 1)
        if obs_type == "image":
            channels = 4 if self.instance_task else 3
            self.observation_space: spaces.Space = spaces.Box(0, 255, (self.image_size, self.image_size, channels), np.uint8)
        else:
            size = 5 + 7 * self.num_objects + (self.num_objects if self.instance_task else 0)
            self.observation_space = spaces.Box(-np.inf, np.inf, (size,), np.float32)

        self._scene = self._new_scene()
        self._scene_resets = 0
        self._view_matrix: list[float] = []
        self._projection_matrix: list[float] = []
        self._steps = 0
        self.target_index = 0
        self._expert_plan: expert.GraspPlan | None = None

    # --- gymnasium API -------------------------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """
        New objects, a new camera jitter, the arm back at its start pose.

        :param seed: seeds ``self.np_random``, the only source of randomness
        :param options: unused
        :return: the first observation and ``{"is_success": False, "grasp_attempted": False, "object_lifted": False}``
        """
        super().reset(seed=seed)
        if self._scene_resets >= SCENE_RESETS:
            self._scene.close()
            self._scene = self._new_scene()
            self._scene_resets = 0
        self._scene_resets += 1
        rng = self.np_random
        jitter = self.camera_random * rng.uniform(-1.0, 1.0, size=3)
        client = self._scene.client
        self._view_matrix = client.computeViewMatrixFromYawPitchRoll(
            _CAMERA_TARGET, _CAMERA_DISTANCE, _CAMERA_YAW + 3.0 * jitter[0], _CAMERA_PITCH + 3.0 * jitter[1], 0.0, 2
        )
        self._projection_matrix = client.computeProjectionMatrixFOV(_CAMERA_FOV + 2.0 * jitter[2], 1.0, 0.01, 10.0)
        chosen = rng.choice(len(self._urdfs), size=self.num_objects, replace=False)
        self._scene.clear(START_POSITION, 0.0)
        objects = [self._urdfs[i] for i in chosen]
        broken = [urdf for urdf in objects if urdf in self._broken_urdfs]
        if broken:
            warnings.warn(
                f"{type(self).__name__}(version={self.version}): {broken[0]} has only NaN vertices: it is drawn as "
                "nothing and cannot be grasped (it falls through the tray; its pose in state observations can be NaN or "
                "1e30), and the scripted expert aims at it and fails. Version 2 (the -v2 ids) leaves it out (docs/kuka.md)",
                stacklevel=2,
            )
        self._scene.add_objects(objects, rng, self._settings.settle_steps, SETTLE_TIME_STEP)
        self.target_index = int(rng.integers(self.num_objects)) if self.instance_task else 0
        self._steps = 0
        self._expert_plan = None
        return self._observation(), self._info(grasp_attempted=False, lifted=np.zeros(self.num_objects, dtype=bool))

    def step(self, action: np.ndarray | int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """
        :param action: a continuous ``(dx, dy, dz, dyaw, grasp)`` in [-1, 1] or a discrete action index
        :return: observation, reward (1.0 for a successful grasp, else 0.0), terminated (a grasp was attempted),
            truncated (``max_steps`` reached without a grasp), info
        """
        move, grasp = self._decode(action)
        arm = self._scene.arm
        position = np.clip(arm.target_position + MAX_MOVE * move[:3], WORKSPACE_LOW, WORKSPACE_HIGH)
        yaw = float(np.clip(arm.target_yaw + MAX_YAW * move[3], -np.pi, np.pi))
        arm.command(position, yaw, OPEN_FINGER_ANGLE)
        self._scene.simulate(ACTION_REPEAT)
        self._steps += 1
        lifted = np.zeros(self.num_objects, dtype=bool)
        if grasp:
            lifted = self._grasp()
        info = self._info(grasp_attempted=grasp, lifted=lifted)
        reward = 1.0 if info["is_success"] else 0.0
        truncated = not grasp and self._steps >= self.max_steps
        return self._observation(), reward, grasp, truncated, info

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """:return: with ``render_mode="rgb_array"``, a ``RENDER_SIZE`` square uint8 RGB view from the observation camera"""
        if self.render_mode != "rgb_array":
            return None
        return self._scene.camera_image(RENDER_SIZE, self._view_matrix, self._projection_matrix, segmentation=False)[0]

    def close(self) -> None:
        """Disconnect this env's physics client."""
        self._scene.close()

    # --- privileged expert ---------------------------------------------------------------------------------------

    def expert_action(self) -> np.ndarray | int:
        """
        The scripted expert's action for the current state, in this env's action space. It reads simulator state
        (object meshes and poses), not the observation: line the open fingers up with the narrowest side of an
        object (the target in the instance task; otherwise the one with most room around it), descend, grasp.

        :return: a float32 array for the continuous action space, an int for the discrete one
        """
        if not self._scene.object_uids:
            raise gymnasium.error.ResetNeeded("Call reset() before expert_action(): there are no objects yet")
        if self._expert_plan is None:
            n_objects = self.num_objects
            vertices = [self._scene.object_vertices(i) for i in range(n_objects)]
            poses = [self._scene.object_pose(i) for i in range(n_objects)]
            candidates = [self.target_index] if self.instance_task else list(range(n_objects))
            arm = self._scene.arm
            grid = None
            if self.action_type == "discrete":
                grid = expert.DiscreteGrid(arm.target_position[:2].copy(), arm.target_yaw, MAX_MOVE, MAX_YAW)
            self._expert_plan = expert.plan_grasp(vertices, poses, candidates, grid)
        centre, closing_direction = self._expert_plan.in_world(*self._scene.object_pose(self._expert_plan.object_index))
        arm = self._scene.arm
        goal_position, goal_yaw = expert.grasp_pose(centre, closing_direction, arm.target_yaw, GRASP_Z)
        goal_position = np.clip(goal_position, WORKSPACE_LOW, WORKSPACE_HIGH)
        if self.action_type == "continuous":
            return expert.continuous_action(
                arm.target_position, arm.target_yaw, goal_position, goal_yaw, MAX_MOVE, MAX_YAW, align_tolerance=0.01
            )
        return expert.discrete_action(
            arm.target_position, arm.target_yaw, goal_position, goal_yaw, MAX_MOVE, MAX_YAW, DISCRETE_MOVES, GRASP_ACTION
        )

    # --- internals -----------------------------------------------------------------------------------------------

    def _new_scene(self) -> KukaScene:
        settings = self._settings
        return KukaScene(
            TIME_STEP,
            settings.solver_iterations,
            settings.coarse_arm,
            settings.draw_plane,
            settings.coarse_objects,
            settings.static_background,
        )

    def _decode(self, action: np.ndarray | int) -> tuple[np.ndarray, bool]:
        if self.action_type == "discrete":
            index = int(action)
            if not self.action_space.contains(index):
                raise ValueError(f"action must be an integer in [0, {GRASP_ACTION}], got {action!r}")
            if index == GRASP_ACTION:
                return np.zeros(4), True
            return DISCRETE_MOVES[index], False
        array = np.asarray(action, dtype=np.float64)
        if array.shape != (5,) or not np.all(np.isfinite(array)):
            raise ValueError(f"action must be 5 finite numbers (dx, dy, dz, dyaw, grasp), got {action!r}")
        # Like SB3's own envs, out-of-range continuous actions are clipped to the Box rather than rejected.
        array = np.clip(array, -1.0, 1.0)
        return array[:4], bool(array[4] > 0.0)

    def _grasp(self) -> np.ndarray:
        """Close the fingers where the gripper is, lift; :return: which objects ended up lifted."""
        arm = self._scene.arm
        arm.command(arm.target_position, arm.target_yaw, 0.0)
        self._scene.simulate(CLOSE_STEPS)
        lift = arm.target_position.copy()
        lift[2] = LIFT_Z
        arm.command(lift, arm.target_yaw, 0.0)
        self._scene.simulate(LIFT_STEPS)
        positions, _ = self._scene.object_poses()
        return positions[:, 2] > LIFTED_Z

    def _info(self, grasp_attempted: bool, lifted: np.ndarray) -> dict[str, Any]:
        # reset() and step() return the same keys: Minari needs that when it records infos.
        success = bool(lifted[self.target_index]) if self.instance_task else bool(lifted.any())
        return {"is_success": success, "grasp_attempted": bool(grasp_attempted), "object_lifted": bool(lifted.any())}

    def _observation(self) -> np.ndarray:
        arm = self._scene.arm
        if self.obs_type == "state":
            positions, orientations = self._scene.object_poses()
            parts: list[np.ndarray] = [
                arm.end_effector_position(),
                np.array([np.sin(arm.gripper_yaw()), np.cos(arm.gripper_yaw())]),
                np.concatenate([positions, orientations], axis=1).ravel(),
            ]
            if self.instance_task:
                parts.append(np.eye(self.num_objects)[self.target_index])
            return np.concatenate(parts).astype(np.float32)
        rgb, segmentation = self._scene.camera_image(
            self.image_size, self._view_matrix, self._projection_matrix, segmentation=self.instance_task
        )
        if segmentation is None:
            return rgb
        mask = np.where(segmentation == self._scene.object_uids[self.target_index], 255, 0).astype(np.uint8)
        return np.concatenate([rgb, mask[:, :, None]], axis=2)


class KukaInstanceGraspEnv(KukaGraspEnv):
    """
    Instance grasping: as :class:`KukaGraspEnv`, but each episode samples a target object and only lifting it is
    rewarded. Image observations get a fourth channel, the target's segmentation mask (255 on the target, else 0),
    so the image stays one channel-last uint8 Box that SB3's ``CnnPolicy`` takes as is; state observations end
    with a one-hot of the target. ``target_index`` is the target's index among the episode's objects.
    """

    instance_task: ClassVar[bool] = True
