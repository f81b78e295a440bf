"""PointMaze (gymnasium-robotics) as JSRL needs it: sparse reward, episodes that end at the goal (``continuing_task=False``,
so every episode is one attempt), and a privileged expert that plans through the maze's cells by breadth-first search and
follows the waypoints with a PD controller (how Minari generated its own PointMaze datasets), with noise options for
mixed-quality data."""

import tempfile
from collections import deque
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

MAZE_ENV_IDS = {"umaze": "PointMaze_UMaze-v3", "medium": "PointMaze_Medium-v3", "large": "PointMaze_Large-v3"}

Cell = tuple[int, int]


def make_pointmaze_env(maze: str = "medium", **kwargs: Any) -> gym.Env:
    """
    :param maze: ``"umaze"``, ``"medium"`` or ``"large"``
    :param kwargs: further ``gymnasium.make`` arguments (e.g. ``max_episode_steps``)
    :return: the sparse-reward PointMaze env, ending episodes at the goal
    """
    if maze not in MAZE_ENV_IDS:
        raise ValueError(f"Unknown maze {maze!r}: expected one of {sorted(MAZE_ENV_IDS)}")
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    env = gym.make(MAZE_ENV_IDS[maze], continuing_task=False, **kwargs)
    # The v3 mazes write their MuJoCo XML into the system's temporary folder and never delete it (one file per env made,
    # hundreds in a sweep); MuJoCo has loaded the model from it, so it can go.
    xml = Path(env.unwrapped.point_env.fullpath)  # type: ignore[attr-defined]
    if xml.parent == Path(tempfile.gettempdir()) and xml.name.startswith("ant_maze"):
        xml.unlink(missing_ok=True)
    return env


def next_cells(maze_map: list[list[Any]], goal: Cell) -> dict[Cell, Cell]:
    """
    Breadth-first search from the goal over the maze's free cells (4-connected).

    :param maze_map: the maze grid, 1 for walls
    :param goal: the goal cell (row, column)
    :return: for every free cell that can reach the goal, the neighbour one step closer to it (the goal maps to itself)
    """
    rows, columns = len(maze_map), len(maze_map[0])
    step_towards: dict[Cell, Cell] = {goal: goal}
    frontier = deque([goal])
    while frontier:
        cell = frontier.popleft()
        for d_row, d_column in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            neighbour = (cell[0] + d_row, cell[1] + d_column)
            if (
                0 <= neighbour[0] < rows
                and 0 <= neighbour[1] < columns
                and maze_map[neighbour[0]][neighbour[1]] != 1
                and neighbour not in step_towards
            ):
                step_towards[neighbour] = cell
                frontier.append(neighbour)
    return step_towards


class PointMazeExpert:
    """
    Waypoint planner + PD controller for PointMaze: head for the centre of the next cell on the shortest cell path to
    the goal (the goal itself once in its cell), with ``action = kp * (waypoint - position) - kd * velocity``.
    Has SB3's ``predict``, so it is a guide and a collection policy.

    :param maze: the env's maze (``env.unwrapped.maze``)
    :param noise: std of Gaussian noise added to every action (before clipping to [-1, 1]): mixed-quality data
    :param random_action_probability: probability of a uniformly random action instead: mixed-quality data
    :param kp: proportional gain
    :param kd: derivative gain (on the velocity)
    :param seed: seed of the noise
    """

    def __init__(
        self,
        maze: Any,
        noise: float = 0.0,
        random_action_probability: float = 0.0,
        kp: float = 10.0,
        kd: float = 1.0,
        seed: int | None = None,
    ) -> None:
        if noise < 0.0:
            raise ValueError(f"noise must be >= 0, got {noise}")
        if not 0.0 <= random_action_probability <= 1.0:
            raise ValueError(f"random_action_probability must be in [0, 1], got {random_action_probability}")
        self.maze = maze
        self.noise = noise
        self.random_action_probability = random_action_probability
        self.kp = kp
        self.kd = kd
        self.rng = np.random.default_rng(seed)
        self._plans: dict[Cell, dict[Cell, Cell]] = {}

    def waypoint(self, position: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """:return: the point the controller heads for from ``position`` towards ``goal``"""
        goal_cell: Cell = tuple(int(value) for value in self.maze.cell_xy_to_rowcol(goal))  # type: ignore[assignment]
        cell: Cell = tuple(int(value) for value in self.maze.cell_xy_to_rowcol(position))  # type: ignore[assignment]
        if goal_cell not in self._plans:
            self._plans[goal_cell] = next_cells(self.maze.maze_map, goal_cell)
        next_cell = self._plans[goal_cell].get(cell, goal_cell)
        if next_cell == goal_cell:
            return np.asarray(goal, dtype=np.float64)
        return np.asarray(self.maze.cell_rowcol_to_xy(np.array(next_cell)), dtype=np.float64)

    def predict(
        self,
        observation: dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """
        :param observation: a batch of PointMaze observations (``observation``, ``achieved_goal``, ``desired_goal``)
        :param deterministic: ignored: the noise options are part of this policy
        :return: one action in [-1, 1]^2 per observation, and no state
        """
        states = np.asarray(observation["observation"], dtype=np.float64)
        goals = np.asarray(observation["desired_goal"], dtype=np.float64)
        actions = np.empty((len(states), 2), dtype=np.float32)
        for index, (agent, goal) in enumerate(zip(states, goals, strict=True)):
            position, velocity = agent[:2], agent[2:4]
            action = self.kp * (self.waypoint(position, goal) - position) - self.kd * velocity
            if self.noise > 0.0:
                action = action + self.rng.normal(0.0, self.noise, size=2)
            if self.random_action_probability > 0.0 and self.rng.random() < self.random_action_probability:
                action = self.rng.uniform(-1.0, 1.0, size=2)
            actions[index] = np.clip(action, -1.0, 1.0)
        return actions, None
