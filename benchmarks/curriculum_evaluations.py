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
from typing import Any

from sb3_jsrl.sweep.storage import RESULT, open_storage, read_result


def seed_rows(trial: Path, result: dict[str, Any]) -> tuple[int, dict[int, tuple[int, float]], dict[int, float], int, int]:
    """
    :param trial: the trial's folder
    :param result: its complete result.json
    :return: the seed, timestep -> (stage, combined policy's mean return), timestep -> the learner's success rate
        alone (its mean return when the env reports no success), the last stage and the number of stages
    """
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
    store = open_storage(args.storage)
    cell = f"trials/{args.task}/{args.method}"
    keys = [key.rsplit("/", 1)[0] for key in store.find(cell, RESULT)]
    finished = [(key, result) for key in keys if (result := read_result(store, key)) is not None]
    if not finished:
        raise SystemExit(f"no finished trial in {store.locate(cell)}")
    seeds = sorted((seed_rows(Path(store.locate(key)), result) for key, result in finished), key=lambda row: row[0])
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
