"""
The combined policy's side of a JSRL sweep cell: the curriculum's own evaluations (guide for the stage's first h
steps, learner after), saved in each trial's ``jsrl_state.json``, beside the sweep's curve of the learner alone.
A sweep report plots only the learner alone; this shows whether the pair kept the guide's level and how far the
curriculum went.

Run: ``python benchmarks/curriculum_evaluations.py runs/warm_start --task medium_10k --method jsrl``; prints a
Markdown table (one row per evaluation step: the stage and both scores, per seed) and each seed's last stage.
"""

import argparse
import json
from pathlib import Path


def seed_rows(trial: Path) -> tuple[int, dict[int, tuple[int, float]], dict[int, float], int, int]:
    """
    :return: the seed, timestep -> (stage, combined policy's mean return), timestep -> the learner's success rate
        alone (its mean return when the env reports no success), the last stage and the number of stages
    """
    result = json.loads((trial / "result.json").read_text())
    state = json.loads((trial / "jsrl_state.json").read_text())
    if not state or "curriculum" not in state:
        raise ValueError(f"{trial} has no curriculum in jsrl_state.json (a JSRL-Random or non-JSRL method?)")
    curriculum = state["curriculum"]
    combined = {e["timestep"]: (e["stage"], e["mean_return"]) for e in curriculum["evaluations"]}
    alone = {step: (success if success is not None else mean_return) for step, mean_return, success in result["curve"]}
    return int(result["seed"]), combined, alone, int(curriculum["stage"]), len(curriculum["horizons"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("storage", type=Path)
    parser.add_argument("--task", required=True)
    parser.add_argument("--method", required=True)
    args = parser.parse_args()
    cell = args.storage / "trials" / args.task / args.method
    trials = sorted((t for t in cell.glob("seed_*") if (t / "result.json").is_file()), key=lambda t: int(t.name[5:]))
    if not trials:
        raise SystemExit(f"no finished trial in {cell}")
    seeds = [seed_rows(trial) for trial in trials]
    print("| step | " + " | ".join(f"seed {seed}: stage, pair, alone" for seed, *_ in seeds) + " |")
    print("|---" * (len(seeds) + 1) + "|")
    for step in sorted(set().union(*(combined for _, combined, *_ in seeds))):
        cells = []
        for _, combined, alone, _, _ in seeds:
            stage, pair = combined.get(step, (None, None))
            cells.append("-" if stage is None else f"{stage}, {pair:.2f}, {alone.get(step, float('nan')):.2f}")
        print(f"| {step} | " + " | ".join(cells) + " |")
    print("\nLast stage (of " + str(seeds[0][4]) + "): " + ", ".join(f"seed {s}: {last}" for s, _, _, last, _ in seeds))


if __name__ == "__main__":
    main()
