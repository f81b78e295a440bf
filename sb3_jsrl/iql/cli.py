"""``sb3-jsrl iql``: train an IQL guide offline from a Minari dataset, as ``sb3-jsrl bc`` trains a BC guide."""

import argparse
import json
from typing import Any

import gymnasium as gym
from gymnasium import spaces


def add_iql_subcommand(subparsers: Any) -> None:
    """
    :param subparsers: the ``sb3-jsrl`` parser's subparsers; adds ``iql``
    """
    parser = subparsers.add_parser("iql", help="train an IQL guide offline from a Minari dataset")
    parser.add_argument("--dataset", required=True, help="local Minari dataset id (MINARI_DATASETS_PATH honoured)")
    parser.add_argument("--out", required=True, help="where to save the model (e.g. guides/iql_medium.zip)")
    parser.add_argument(
        "--env", help="gymnasium env id giving the spaces (module:Id imports the module first); default: the dataset's env"
    )
    parser.add_argument("--env-kwargs", type=json.loads, default={}, help="JSON object of gymnasium.make kwargs")
    parser.add_argument(
        "--trusted",
        action="store_true",
        help="without --env, make the dataset's env from its stored spec (entry point and wrappers), which imports and "
        "calls what the file names; by default only a registered gymnasium id is made",
    )
    parser.add_argument("--gradient-steps", type=int, default=100_000, help="offline updates (IQL paper: 1e6)")
    parser.add_argument("--expectile", type=float, default=0.7, help="0.7 for locomotion and mazes, 0.9 for AntMaze")
    parser.add_argument("--temperature", type=float, default=3.0, help="3.0 for locomotion and mazes, 10.0 for AntMaze")
    parser.add_argument("--reward-shift", type=float, default=0.0, help="added to every reward (AntMaze: -1)")
    parser.add_argument("--net-arch", type=int, nargs="*", default=[256, 256], help="hidden layer sizes")
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--learning-rate", type=float, default=3e-4)
    parser.add_argument("--no-normalize-observations", action="store_true", help="do not standardise observations")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-env", help="gymnasium env id to evaluate the guide in (module:Id imports the module first)")
    parser.add_argument("--eval-env-kwargs", type=json.loads, default={}, help="JSON object of gymnasium.make kwargs")
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.set_defaults(run=_run_iql)


def policy_name(observation_space: spaces.Space) -> str:
    """:return: the IQL policy alias SB3 would pick for the space: MultiInputPolicy, CnnPolicy or MlpPolicy"""
    from stable_baselines3.common.preprocessing import is_image_space

    if isinstance(observation_space, spaces.Dict):
        return "MultiInputPolicy"
    return "CnnPolicy" if is_image_space(observation_space) else "MlpPolicy"


def _make_env(args: argparse.Namespace) -> gym.Env:
    from sb3_jsrl.data import load_dataset, make_dataset_env

    if args.env:
        return gym.make(args.env, **args.env_kwargs)
    dataset = load_dataset(args.dataset)
    try:
        return make_dataset_env(dataset, trusted=args.trusted, **args.env_kwargs)
    except gym.error.Error as error:
        raise ValueError(f"The dataset {dataset.id!r} records an env that cannot be made: pass --env ({error})") from error


def _run_iql(args: argparse.Namespace) -> None:
    from sb3_jsrl.common.evaluation import evaluation_line
    from sb3_jsrl.iql import IQL

    env = _make_env(args)
    try:
        model = IQL(
            policy_name(env.observation_space),
            env,
            learning_rate=args.learning_rate,
            batch_size=args.batch_size,
            expectile=args.expectile,
            temperature=args.temperature,
            reward_shift=args.reward_shift,
            normalize_observations=not args.no_normalize_observations,
            policy_kwargs={"net_arch": args.net_arch},
            seed=args.seed,
        )
        model.learn_offline(args.dataset, gradient_steps=args.gradient_steps, progress_bar=not args.no_progress)
    finally:
        env.close()
    model.save(args.out)
    statistics = model.train_statistics
    print(
        f"trained on {args.dataset} for {args.gradient_steps} gradient steps; means of the last "
        f"{min(args.gradient_steps, 1000)}: q loss {statistics['q_loss']:.4g}, value loss {statistics['value_loss']:.4g}, "
        f"actor loss {statistics['actor_loss']:.4g}, advantage weight {statistics['advantage_weight']:.4g}"
    )
    print(f"saved the model to {args.out}")
    if args.eval_env:
        print(evaluation_line(model, args.eval_env, args.eval_env_kwargs, args.eval_episodes, args.seed))
