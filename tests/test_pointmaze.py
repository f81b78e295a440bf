import tempfile

import pytest

pytest.importorskip("minari", reason='needs the "data" extra: pip install -e ".[data]"')
pytest.importorskip("gymnasium_robotics", reason='needs the "data" extra: pip install -e ".[data]"')

import gymnasium as gym
import numpy as np
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_jsrl.cli import main
from sb3_jsrl.data.pointmaze import generate_pointmaze_dataset
from sb3_jsrl.envs.pointmaze import PointMazeExpert, make_pointmaze_env, next_cells


def test_bfs_steps_along_the_shortest_path_around_walls():
    maze_map = [
        [1, 1, 1, 1, 1],
        [1, 0, 1, 0, 1],
        [1, 0, 0, 0, 1],
        [1, 1, 1, 1, 1],
    ]
    plan = next_cells(maze_map, goal=(1, 3))
    path, cell = [(1, 1)], (1, 1)
    while cell != (1, 3):
        cell = plan[cell]
        path.append(cell)
    assert path == [(1, 1), (2, 1), (2, 2), (2, 3), (1, 3)]
    assert (0, 0) not in plan and plan[(1, 3)] == (1, 3)


def success_rate(maze: str, n_episodes: int, **expert_kwargs) -> float:
    env = Monitor(make_pointmaze_env(maze))
    expert = PointMazeExpert(env.unwrapped.maze, seed=0, **expert_kwargs)
    successes = []
    env.reset(seed=0)

    def record(local_vars, _globals):
        if local_vars["done"]:
            successes.append(local_vars["info"]["success"])

    evaluate_policy(expert, env, n_eval_episodes=n_episodes, callback=record)
    env.close()
    return float(np.mean(successes))


@pytest.mark.parametrize("maze", ["medium", "large"])
def test_the_expert_reaches_the_goal(maze):
    # Measured on 50 episodes each: 100% on Medium and Large, with and without noise 0.2.
    assert success_rate(maze, 5) == 1.0
    assert success_rate(maze, 5, noise=0.2) == 1.0


def test_making_a_maze_leaves_no_file_in_the_system_temporary_folder(tmp_path, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    env = make_pointmaze_env("umaze")
    env.reset(seed=0)
    env.step(env.action_space.sample())  # the model was loaded before its file went
    env.close()
    assert list(tmp_path.iterdir()) == []


def test_random_actions_make_mixed_quality_data():
    # Every action random: the point wanders and rarely reaches the goal within the 600 steps of Medium.
    assert success_rate("medium", 3, random_action_probability=1.0) < 1.0


def test_a_generated_dataset_has_the_exact_size_and_episodes_end_at_the_goal():
    dataset = generate_pointmaze_dataset("jsrl/pointmaze-medium/expert-v0", "medium", n_transitions=1000, progress_bar=False)
    assert dataset.total_steps == 1000
    assert set(dataset.observation_space.spaces) == {"observation", "achieved_goal", "desired_goal"}
    episodes = list(dataset.iterate_episodes())
    assert all(episode.terminations[-1] and episode.rewards[-1] == 1.0 for episode in episodes[:-1])
    assert episodes[-1].truncations[-1]
    assert dataset.recover_environment().spec.kwargs["continuing_task"] is False


def test_bad_expert_options_are_refused():
    env = make_pointmaze_env("medium")
    with pytest.raises(ValueError, match="noise must be >= 0"):
        PointMazeExpert(env.unwrapped.maze, noise=-1.0)
    with pytest.raises(ValueError, match=r"random_action_probability must be in \[0, 1\]"):
        PointMazeExpert(env.unwrapped.maze, random_action_probability=2.0)
    with pytest.raises(ValueError, match="Unknown maze 'huge'"):
        make_pointmaze_env("huge")


def test_cli_pointmaze(capsys):
    arguments = ["pointmaze", "--maze", "large", "--transitions", "300", "--noise", "0.2", "--dataset-id", "jsrl/pm-v0"]
    assert main([*arguments, "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("wrote jsrl/pm-v0: ") and printed.strip().endswith(" episodes, 300 transitions")


def test_the_registered_id_makes_the_sparse_maze_that_ends_at_the_goal():
    env = gym.make("sb3_jsrl/PointMaze-v0", maze="umaze")
    assert env.unwrapped.continuing_task is False and env.unwrapped.reward_type == "sparse"
    assert env.observation_space == make_pointmaze_env("umaze").observation_space
