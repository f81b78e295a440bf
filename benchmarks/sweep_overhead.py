"""
The sweep runner's own overhead: a sweep of busy-loop trials (``trial_kind: busy``, each keeps one core busy for
``--seconds``) against the ideal wall time, trials x seconds / cores. Set-up and steady state are timed apart:

- set-up: Ray's start (``ray.init``), then, inside the first sweep, the workers' warm-up (each worker process imports
  the trial code, torch and SB3, before the first trial is dispatched to it; ``SweepSummary.setup_s``);
- steady state: the trials of that first sweep (``SweepSummary.trials_s``), and a second sweep on the warm workers
  (its whole wall time).

Run: ``python benchmarks/sweep_overhead.py [--trials 20] [--seconds 1] [--cores 2] [--fresh-process]``
Writes ``benchmarks/.cache/sweep_overhead.json`` (``sweep_overhead_fresh.json`` with ``--fresh-process``).
"""

import argparse
import json
import os
import shutil
import time
from pathlib import Path

import ray

from sb3_jsrl.sweep import SweepSummary, run_sweep, spec_from_dict

CACHE = Path(__file__).parent / ".cache"


def busy_spec(name: str, trials: int, seconds: float, fresh_process: bool) -> dict:
    """:return: a spec of ``trials`` busy trials (one task, one method, one seed per trial)"""
    return {
        "name": name,
        "budget": 1,
        "eval": {"freq": 1, "episodes": 1},
        "seeds": list(range(trials)),
        "tasks": {"busy": {"env": "CartPole-v1"}},
        "methods": {"loop": {"algo": "dqn"}},
        "trial_kind": "busy",
        "busy_seconds": seconds,
        "resources": {"cpu": 1, "fresh_process": fresh_process},
    }


def timed_sweep(spec: dict, storage: Path) -> tuple[float, SweepSummary]:
    """:return: the wall time of one sweep of ``spec`` (its storage emptied first), and its summary"""
    shutil.rmtree(storage, ignore_errors=True)
    start = time.perf_counter()
    summary = run_sweep(spec_from_dict(spec), storage, quiet=True)
    elapsed = time.perf_counter() - start
    if summary.finished != len(spec["seeds"]):
        raise RuntimeError(f"the sweep finished {summary.finished} of {len(spec['seeds'])} trials")
    return elapsed, summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--seconds", type=float, default=1.0)
    parser.add_argument("--cores", type=int, default=2)
    parser.add_argument("--fresh-process", action="store_true", help="a new worker process per trial (max_calls=1)")
    args = parser.parse_args()

    load_before = os.getloadavg()[0]
    start = time.perf_counter()
    ray.init(num_cpus=args.cores, include_dashboard=False, object_store_memory=100 * 1024**2, log_to_driver=False)
    ray_start = time.perf_counter() - start
    ideal = args.trials * args.seconds / args.cores
    label = "fresh process per trial" if args.fresh_process else "workers reused"
    try:
        spec = busy_spec("overhead", args.trials, args.seconds, args.fresh_process)
        cold, first = timed_sweep(spec, CACHE / "runs" / "overhead")
        warm, _ = timed_sweep(spec, CACHE / "runs" / "overhead")
    finally:
        ray.shutdown()
    load_after = os.getloadavg()[0]
    figures = {
        "mode": label,
        "ideal_s": ideal,
        "ray_start_s": ray_start,
        "first_sweep_setup_s": first.setup_s,
        "first_sweep_trials_s": first.trials_s,
        "first_sweep_s": cold,
        "second_sweep_s": warm,
        "setup_s": ray_start + first.setup_s,
        "steady_ratio_first_sweep": first.trials_s / ideal,
        "steady_ratio_second_sweep": warm / ideal,
        "first_sweep_ratio": cold / ideal,
        "load_average_1min": [load_before, load_after],
    }
    print(f"{args.trials} trials of {args.seconds} s on {args.cores} cores, {label}: ideal {ideal:.2f} s")
    print(f"load average (1 min) before / after: {load_before:.1f} / {load_after:.1f}")
    print(f"set-up: Ray start {ray_start:.1f} s + workers' warm-up {first.setup_s:.1f} s = {ray_start + first.setup_s:.1f} s")
    print(f"steady state, first sweep's trials: {first.trials_s:.2f} s = {first.trials_s / ideal:.2f} x ideal")
    print(f"steady state, second sweep (warm workers, whole call): {warm:.2f} s = {warm / ideal:.2f} x ideal")
    print(f"first sweep, whole call (warm-up included): {cold:.2f} s = {cold / ideal:.2f} x ideal")
    CACHE.mkdir(exist_ok=True)
    (CACHE / f"sweep_overhead{'_fresh' if args.fresh_process else ''}.json").write_text(json.dumps(figures, indent=1))


if __name__ == "__main__":
    main()
