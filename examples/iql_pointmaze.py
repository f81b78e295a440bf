"""
The JSRL paper's guide: IQL trained offline on PointMaze data, then a fresh IQL learner with that guide rolling in.

The script makes a small noisy-expert PointMaze dataset itself (Minari, nothing downloaded), trains an IQL guide on it
offline, saves it, and hands it to ``JSRLCallback`` as the spec ``"iql:PATH"`` (loaded without unpickling). The
learner is a fresh IQL model with 25% of every batch from the same data, the paper's D4RL setting (docs/iql.md).
The callback prints its plan, one line per evaluation and the stages passed; the script prints the guide's and the
learner's success and draws the curriculum (horizon and evaluations against steps) into ``--out``.
Needs the ``data`` extra (minari, gymnasium-robotics) and, for the PNG, ``bench`` (matplotlib).
Run: ``python examples/iql_pointmaze.py [--steps 30000] [--seed 0] [--out DIR]``, or ``--smoke`` for a run of seconds.
"""

import argparse
import os
import tempfile
from pathlib import Path

from stable_baselines3.common.env_util import make_vec_env

from sb3_jsrl import JSRLCallback
from sb3_jsrl.cli import plot_curriculum
from sb3_jsrl.common.evaluation import evaluate_with_success, evaluation_summary
from sb3_jsrl.data import generate_pointmaze_dataset, make_pointmaze_env
from sb3_jsrl.iql import IQL

DATASET_ID = "jsrl/pointmaze-umaze/noisy-v0"
CACHE = Path(__file__).resolve().parent / ".cache"  # git-ignored


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=30_000, help="online steps of the learner")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=str(CACHE / "iql_pointmaze"), help="folder for the guide and the PNG")
    parser.add_argument("--data-dir", default=None, help="MINARI_DATASETS_PATH for the generated dataset")
    parser.add_argument("--smoke", action="store_true", help="a tiny budget, to check the script runs (seconds)")
    args = parser.parse_args()
    os.environ["MINARI_DATASETS_PATH"] = args.data_dir or tempfile.mkdtemp(prefix="sb3_jsrl_pointmaze_")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.smoke:
        n_transitions, gradient_steps, steps, net_arch, n_episodes, eval_freq = 500, 20, 400, [16], 1, 100
    else:
        n_transitions, gradient_steps, steps, net_arch, n_episodes, eval_freq = (
            10_000,
            20_000,
            args.steps,
            [256, 256],
            10,
            2000,
        )
    iql_kwargs = {"policy_kwargs": {"net_arch": net_arch}, "seed": args.seed}

    generate_pointmaze_dataset(DATASET_ID, "umaze", n_transitions=n_transitions, noise=0.3, seed=args.seed, progress_bar=False)
    print(f"Dataset {DATASET_ID}: {n_transitions} transitions under {os.environ['MINARI_DATASETS_PATH']}")
    guide = IQL("MultiInputPolicy", make_pointmaze_env("umaze"), **iql_kwargs)
    guide.learn_offline(DATASET_ID, gradient_steps=gradient_steps)
    guide_path = out / "iql_guide.zip"
    guide.save(guide_path)
    eval_env = make_vec_env(lambda: make_pointmaze_env("umaze"), seed=args.seed + 10_000)
    print(
        f"IQL guide ({gradient_steps} offline updates, saved to {guide_path}) alone: "
        f"{evaluation_summary(*evaluate_with_success(guide, eval_env, n_episodes))}"
    )

    learner = IQL("MultiInputPolicy", make_pointmaze_env("umaze"), offline_dataset=DATASET_ID, learning_starts=0, **iql_kwargs)
    callback = JSRLCallback(
        guide=f"iql:{guide_path}",
        eval_env=eval_env,
        n_stages=5,
        eval_freq=eval_freq,
        n_eval_episodes=n_episodes,
        n_guide_episodes=2 * n_episodes,
    )
    learner.learn(steps, callback=callback)
    print(f"IQL + JSRL alone: {evaluation_summary(*evaluate_with_success(learner, eval_env, n_episodes))}")
    plot_curriculum(learner.jsrl_state, str(out / "curriculum.png"), title="IQL + JSRL, PointMaze UMaze")
    print(f"Curriculum plot: {out / 'curriculum.png'}")


if __name__ == "__main__":
    main()
