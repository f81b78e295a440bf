"""The physics scene of the grasping task: one private PyBullet client with a table, a tray, the arm and objects."""

import numpy as np

from sb3_jsrl.envs.kuka.assets import asset
from sb3_jsrl.envs.kuka.bullet import BulletClient, connect, pybullet
from sb3_jsrl.envs.kuka.meshes import ARM_SDF, coarse_arm_sdf, coarse_object_urdf
from sb3_jsrl.envs.kuka.robot import OPEN_FINGER_ANGLE, KukaArm

# Top of the tray's flat floor and its extent in x-y (the walls slope outwards from there), measured on tray.urdf
# as placed below; objects whose outline stays on the flat floor do not roll away while the episode runs.
TRAY_FLOOR_Z = -0.184
FLOOR_LOW = np.array([0.43, -0.158])
FLOOR_HIGH = np.array([0.85, 0.283])
# Object centres are drawn from this part of the floor: the arm reaches it, and the arm hides it least from the camera.
SPAWN_LOW = np.array([0.47, -0.11])
SPAWN_HIGH = np.array([0.70, 0.13])
_SPAWN_TRIES = 30
OBJECT_ROLLING_FRICTION = 0.01


class KukaScene:
    """
    Owns the env's ``BulletClient`` (``DIRECT``, so several envs can live in one process) and the bodies in it.
    The table, tray and arm are loaded once; each episode only swaps the objects.

    :param time_step: physics step in seconds
    :param solver_iterations: constraint solver iterations per physics step
    :param coarse_arm: draw the arm with coarse meshes (:func:`~sb3_jsrl.envs.kuka.meshes.coarse_arm_sdf`)
    :param draw_plane: draw the ground plane under the table (seen only at the edges of a jittered camera's view)
    :param coarse_objects: draw the objects with coarse meshes (:func:`~sb3_jsrl.envs.kuka.meshes.coarse_object_urdf`)
    :param static_background: draw the bodies that never move (plane, table, tray) once per camera, in a second
        client, and the moving ones (arm, objects) over that image by depth
    """

    def __init__(
        self,
        time_step: float,
        solver_iterations: int,
        coarse_arm: bool = False,
        draw_plane: bool = True,
        coarse_objects: bool = False,
        static_background: bool = False,
    ) -> None:
        self.client = connect()
        self.client.setPhysicsEngineParameter(numSolverIterations=solver_iterations, deterministicOverlappingPairs=1)
        self.time_step = time_step
        self.client.setTimeStep(time_step)
        self.client.setGravity(0.0, 0.0, -10.0)
        static = _load_static_bodies(self.client)
        self.arm = KukaArm(self.client, coarse_arm_sdf() if coarse_arm else asset(ARM_SDF))
        self.coarse_objects = coarse_objects
        # TinyRenderer transforms every triangle it is given and skips only fully transparent shapes. The arm's
        # base and first link never enter the camera's view (checked over the workspace with full camera jitter).
        hidden = [(self.arm.uid, -1), (self.arm.uid, 0)]
        if static_background:
            hidden += [(body, -1) for body in static]
        elif not draw_plane:
            hidden.append((static[0], -1))
        # Per image the static bodies cost as much as the arm: TinyRenderer visits every pixel of each triangle's
        # bounding box, and the table's and tray's triangles span the whole image. Drawn once in a client of their
        # own, they cost one image per camera; a per-pixel depth test composites the moving bodies over them.
        self._background = None
        self._background_images: dict[int, tuple[tuple[float, ...], tuple[float, ...], np.ndarray, np.ndarray]] = {}
        if static_background:
            self._background = connect()
            background_bodies = _load_static_bodies(self._background)
            if not draw_plane:
                self._background.changeVisualShape(background_bodies[0], -1, rgbaColor=[0.0, 0.0, 0.0, 0.0])
        for body, link in hidden:
            self.client.changeVisualShape(body, link, rgbaColor=[0.0, 0.0, 0.0, 0.0])
        self.object_uids: list[int] = []
        self._empty_state: int | None = None
        self._connected = True

    def simulate(self, n_steps: int) -> None:
        """:param n_steps: number of physics steps to run"""
        for _ in range(n_steps):
            self.client.stepSimulation()

    def clear(self, arm_position: np.ndarray, arm_yaw: float) -> None:
        """
        Remove the objects and bring the arm back to its start pose, with the solver's caches as after the first
        call, so that an episode does not depend on the ones before it (same seed, same episode, bit for bit).

        :param arm_position: the end effector's start position (the same at every call)
        :param arm_yaw: the gripper's start yaw (the same at every call)
        """
        # Removing in reverse order hands the same body ids back to the next episode's objects.
        for uid in reversed(self.object_uids):
            self.client.removeBody(uid)
        self.object_uids = []
        if self._empty_state is None:
            self.arm.reset(arm_position, arm_yaw)
            self._empty_state = self.client.saveState()
        else:
            # restoreState brings back the joint positions, velocities and contact information, not the motor targets.
            self.client.restoreState(stateId=self._empty_state)
            self.arm.command(arm_position, arm_yaw, OPEN_FINGER_ANGLE)

    def add_objects(self, urdfs: list[str], rng: np.random.Generator, settle_steps: int, settle_time_step: float) -> None:
        """
        Drop objects at random places, apart from each other where possible (rejection sampling of their outlines;
        an object that finds no free place is dropped on top), and let them settle.

        :param urdfs: the objects to load
        :param rng: the env's random generator (positions and yaws)
        :param settle_steps: physics steps to let the objects come to rest
        :param settle_time_step: their length (s): coarser than the episode's steps, for a cheap reset
        """
        placed: list[tuple[np.ndarray, np.ndarray]] = []
        for urdf in urdfs:
            if self.coarse_objects:
                urdf = coarse_object_urdf(urdf)
            orientation = self.client.getQuaternionFromEuler([0.0, 0.0, rng.uniform(-np.pi, np.pi)])
            # Cached graphics shapes make loading an object ~40% cheaper.
            uid = self.client.loadURDF(urdf, [0.0, 0.0, 0.0], orientation, flags=pybullet.URDF_ENABLE_CACHED_GRAPHICS_SHAPES)
            low, high = (np.array(corner) for corner in self.client.getAABB(uid))
            candidates = rng.uniform(SPAWN_LOW, SPAWN_HIGH, size=(_SPAWN_TRIES, 1, 2))
            centre = candidates[int(np.argmin(self._overlap(candidates + low[:2], candidates + high[:2], placed))), 0]
            floor = TRAY_FLOOR_Z
            for other_low, other_high in placed:
                if np.all(centre + low[:2] < other_high[:2]) and np.all(other_low[:2] < centre + high[:2]):
                    floor = max(floor, float(other_high[2]))
            position = np.array([centre[0], centre[1], floor + 0.002 - low[2]])
            self.client.resetBasePositionAndOrientation(uid, position.tolist(), orientation)
            # The objects are irregular blobs with no rolling resistance of their own: without some they keep rolling
            # and tipping well into the episode.
            self.client.changeDynamics(
                uid, -1, rollingFriction=OBJECT_ROLLING_FRICTION, spinningFriction=OBJECT_ROLLING_FRICTION
            )
            placed.append((low + position, high + position))
            self.object_uids.append(uid)
        self.client.setTimeStep(settle_time_step)
        self.simulate(settle_steps)
        self.client.setTimeStep(self.time_step)

    @staticmethod
    def _overlap(low: np.ndarray, high: np.ndarray, placed: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
        """
        :param low: lower x-y corners of candidate outlines (n, 1, 2)
        :param high: their upper corners (n, 1, 2)
        :param placed: the outlines (3-D bounds) of the objects placed so far
        :return: each candidate's overlap area with the placed outlines plus its area off the flat floor (n,) in m^2
        """
        inside = np.clip(np.minimum(high, FLOOR_HIGH) - np.maximum(low, FLOOR_LOW), 0.0, None).prod(axis=-1)
        off_floor = (high - low).prod(axis=-1) - inside
        if not placed:
            return off_floor[:, 0]
        others_low = np.array([bounds[0][:2] for bounds in placed])[None]
        others_high = np.array([bounds[1][:2] for bounds in placed])[None]
        overlaps = np.clip(np.minimum(high, others_high) - np.maximum(low, others_low), 0.0, None).prod(axis=-1)
        return off_floor[:, 0] + overlaps.sum(axis=1)

    def object_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """:return: the objects' base positions (n, 3) and orientation quaternions (n, 4, x-y-z-w)"""
        poses = [self.client.getBasePositionAndOrientation(uid) for uid in self.object_uids]
        return np.array([pose[0] for pose in poses]).reshape(-1, 3), np.array([pose[1] for pose in poses]).reshape(-1, 4)

    def object_pose(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """
        :param index: which object
        :return: its base position (3,) and rotation matrix (3, 3)
        """
        position, orientation = self.client.getBasePositionAndOrientation(self.object_uids[index])
        return np.array(position), np.array(self.client.getMatrixFromQuaternion(orientation)).reshape(3, 3)

    def object_vertices(self, index: int) -> np.ndarray:
        """
        :param index: which object
        :return: the vertices of its collision mesh in world coordinates (k, 3)
        """
        position, rotation = self.object_pose(index)
        return np.array(self.client.getMeshData(self.object_uids[index])[1]) @ rotation.T + position

    def camera_image(
        self, size: int, view_matrix: list[float], projection_matrix: list[float], segmentation: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """
        :param size: image width and height in pixels
        :param view_matrix: the camera's view matrix
        :param projection_matrix: the camera's projection matrix
        :param segmentation: whether to fill and return the segmentation mask (the RGB image is the same either way)
        :return: the RGB image (size, size, 3) uint8 and the segmentation (size, size) of body ids, or ``None``
            (with ``static_background``, the static bodies' pixels are -1 in it, as is the empty background)
        """
        flags = 0 if segmentation else pybullet.ER_NO_SEGMENTATION_MASK
        rgb, depth, mask = _render(self.client, size, view_matrix, projection_matrix, flags)
        if self._background is not None:
            cached = self._background_images.get(size)
            if cached is None or cached[0] != tuple(view_matrix) or cached[1] != tuple(projection_matrix):
                background_rgb, background_depth, _ = _render(
                    self._background, size, view_matrix, projection_matrix, pybullet.ER_NO_SEGMENTATION_MASK
                )
                cached = (tuple(view_matrix), tuple(projection_matrix), background_rgb, background_depth)
                self._background_images[size] = cached
            # Where a moving body is nearer than the static scene, its pixel is what the z-buffer would have kept.
            front = depth < cached[3]
            rgb = np.where(front[:, :, None], rgb, cached[2])
            mask = np.where(front, mask, -1)
        return rgb, mask if segmentation else None

    def close(self) -> None:
        """Disconnect the clients (idempotent)."""
        if self._connected:
            self.client.disconnect()
            if self._background is not None:
                self._background.disconnect()
            self._connected = False


def _load_static_bodies(client: BulletClient) -> list[int]:
    """:return: the ids of the plane, table and tray, loaded into ``client`` where the task has them"""
    return [
        client.loadURDF(asset("plane.urdf"), [0.0, 0.0, -1.0]),
        client.loadURDF(asset("table/table.urdf"), [0.5, 0.0, -0.82], [0.0, 0.0, 0.0, 1.0]),
        client.loadURDF(asset("tray/tray.urdf"), [0.64, 0.075, -0.19], [0.0, 0.0, 1.0, 0.0]),
    ]


def _render(
    client: BulletClient, size: int, view_matrix: list[float], projection_matrix: list[float], flags: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:return: TinyRenderer's RGB image (size, size, 3) uint8, depth buffer (size, size) and segmentation (size, size)"""
    _, _, rgba, depth, mask = client.getCameraImage(
        size, size, view_matrix, projection_matrix, renderer=pybullet.ER_TINY_RENDERER, flags=flags
    )
    rgb = np.ascontiguousarray(np.asarray(rgba, dtype=np.uint8).reshape(size, size, 4)[:, :, :3])
    return rgb, np.asarray(depth).reshape(size, size), np.asarray(mask).reshape(size, size)
