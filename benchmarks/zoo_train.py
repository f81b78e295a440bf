"""
Train zoo entries with and without JSRL and summarise the zoo's own evaluations (the learner alone, horizon 0).

    python benchmarks/zoo_train.py --algo sac_jsrl --env MountainCarContinuous-v0 --seeds 1 2 --baseline
    python benchmarks/zoo_train.py --summary-only --algo sac_jsrl --env MountainCarContinuous-v0 --baseline

Each run is ``jsrl-zoo train --algo <algo> --env <env> --seed <s>`` with the packaged yml; the baseline is the
base algorithm with the very same yml minus the JSRL keys (``-params vec_env_wrapper:None callback:None``), so
the two differ only by JSRL. Runs go to ``<log-folder>/<algo>/<env>_<n>`` as usual; the summary reads each run's
``evaluations.npz`` (written by the zoo's ``EvalCallback``) and ``args.yml``.
"""

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np
import yaml
from huggingface_sb3 import EnvironmentName

from sb3_jsrl.zoo import JSRL_ALGOS, default_config


def train(algo: str, env_id: str, seed: int, log_folder: str, baseline: bool, extra: list[str]) -> None:
    """
    :param algo: a JSRL algorithm name (the baseline runs its base algorithm)
    :param env_id: the env id (must have an entry in the packaged yml)
    :param seed: the run's seed
    :param log_folder: the zoo's ``-f``
    :param baseline: run the base algorithm without the JSRL keys instead
    :param extra: further rl_zoo3 flags
    """
    command = [sys.executable, "-m", "sb3_jsrl.zoo", "train", "--env", env_id, "--seed", str(seed), "-f", log_folder]
    if baseline:
        command += ["--algo", JSRL_ALGOS[algo], "-conf", str(default_config(algo))]
        command += ["-params", "vec_env_wrapper:None", "callback:None"]
    else:
        command += ["--algo", algo]
    print(" ".join(command[1:]), flush=True)
    subprocess.run([*command, *extra], check=True, stdout=subprocess.DEVNULL)


def summarise(algo: str, env_id: str, log_folder: str, threshold: float | None) -> list[dict[str, float]]:
    """
    :param algo: the zoo algorithm folder name (``sac_jsrl``, ``sac``, ...)
    :param env_id: the env id
    :param log_folder: the zoo's ``-f``
    :param threshold: report the first evaluation whose mean return reaches this
    :return: one row per run: seed, last and best mean return of the zoo's evaluations, first step >= threshold
    """
    rows = []
    for run_dir in sorted(Path(log_folder, algo).glob(f"{EnvironmentName(env_id)}_*")):
        evaluations = run_dir / "evaluations.npz"
        if not evaluations.is_file():
            continue
        with np.load(evaluations) as data:
            timesteps, means = data["timesteps"], data["results"].mean(axis=1)
        args = yaml.load((run_dir / EnvironmentName(env_id) / "args.yml").read_text(), Loader=yaml.UnsafeLoader)
        reached = np.flatnonzero(means >= threshold) if threshold is not None else np.array([])
        rows.append(
            {
                "seed": args["seed"],
                "steps": int(timesteps[-1]),
                "last": float(means[-1]),
                "best": float(means.max()),
                "first_step_at_threshold": float(timesteps[reached[0]]) if len(reached) > 0 else float("nan"),
            }
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", required=True, choices=sorted(JSRL_ALGOS))
    parser.add_argument("--env", required=True)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1])
    parser.add_argument("--baseline", action="store_true", help="also train the base algorithm without JSRL")
    parser.add_argument("--summary-only", action="store_true", help="only summarise the runs already in the log folder")
    parser.add_argument("--threshold", type=float, default=None, help="report when the learner first reaches this")
    parser.add_argument("-f", "--log-folder", default="logs")
    args, extra = parser.parse_known_args()
    if not args.summary_only:
        for seed in args.seeds:
            train(args.algo, args.env, seed, args.log_folder, baseline=False, extra=extra)
            if args.baseline:
                train(args.algo, args.env, seed, args.log_folder, baseline=True, extra=extra)
    for algo in [args.algo, JSRL_ALGOS[args.algo]] if args.baseline else [args.algo]:
        for row in summarise(algo, args.env, args.log_folder, args.threshold):
            print(
                f"{algo:>10} seed {row['seed']}: {row['steps']} steps, learner alone last {row['last']:.2f}, "
                f"best {row['best']:.2f}, first >= threshold at {row['first_step_at_threshold']:.0f}"
            )


if __name__ == "__main__":
    main()
