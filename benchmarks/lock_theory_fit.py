"""
Theorems 4.1 / 4.3 on the combination lock: from a finished (or partial) ``experiments/lock_theory.yml`` sweep, the
environment steps each method needed until the learner alone first opened the lock (success >= the threshold in one
evaluation), against the lock's length H, with exponential (log steps = a + b H) and polynomial
(log steps = a + k log H) fits of the median steps per method.

How censored seeds (never opened within the budget) enter the fits, ``--censored``:

- ``inf`` (default): as +inf in each H's median. A median that is itself +inf (most seeds censored) leaves that H
  out of the method's fit; otherwise the median is a finite seed's count, the same as with the censored seeds
  entered at the budget (with 5 seeds and at most 2 censored, the middle value is finite either way).
- ``drop``: left out; each H's median is over the seeds that opened the lock (a method's fit then leans towards
  its lucky seeds at the H where most were censored).

Either way a method is fitted over at least 3 H, and the better fit is the one with the lower residual sum of
squares of log steps.

Run: ``python benchmarks/lock_theory_fit.py runs/lock_theory [--threshold 0.9] [--censored inf|drop]``; writes
``lock_theory.md`` and ``lock_theory.png`` into the sweep's folder and prints the table. ``make reproduction-tables``
makes both fits' tables from the committed ``scores.csv`` (``benchmarks/reproduction_tables.py``).
"""

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from sb3_jsrl.sweep.report import load_scores


def steps_by_horizon(scores: Any, horizons: dict[str, int], threshold: float) -> dict[tuple[str, int], list[float]]:
    """
    :param scores: the tidy scores of a sweep (``sb3_jsrl.sweep.report.load_scores`` or a report's ``scores.csv``)
    :param horizons: task -> the lock's length H
    :param threshold: the success rate that counts as opened
    :return: (method, H) -> steps per seed in seed order (``inf`` when censored)
    """
    steps: dict[tuple[str, int], list[float]] = {}
    for (task, method, _seed), curve in scores.sort_values(["seed", "timestep"]).groupby(["task", "method", "seed"]):
        opened = curve[curve["success_rate"] >= threshold]
        steps.setdefault((method, horizons[task]), []).append(float(opened["timestep"].iloc[0]) if len(opened) else np.inf)
    return steps


def steps_to_open(storage: Path, threshold: float) -> tuple[dict[tuple[str, int], list[float]], dict[str, int], int]:
    """
    :return: (method, H) -> steps per seed (``inf`` when censored), task -> H, and the budget
    """
    sweep = json.loads((storage / "sweep.json").read_text())
    horizons = {task: int(entry["env_kwargs"]["horizon"]) for task, entry in sweep["tasks"].items()}
    return steps_by_horizon(load_scores(storage), horizons, threshold), horizons, int(sweep["budget"])


def medians(steps: dict[tuple[str, int], list[float]], method: str, censored: str) -> dict[int, float]:
    """
    :param censored: ``inf`` (censored seeds as +inf) or ``drop`` (left out)
    :return: H -> the median steps of ``method`` at the H it can be fitted at (a finite median)
    """
    if censored not in ("inf", "drop"):
        raise ValueError(f"censored must be 'inf' or 'drop', got {censored!r}")
    result = {}
    for (name, h), values in sorted(steps.items()):
        kept = np.array(values) if censored == "inf" else np.array([v for v in values if np.isfinite(v)])
        if name == method and kept.size and np.isfinite(np.median(kept)):
            result[h] = float(np.median(kept))
    return result


def fit(horizons: np.ndarray, medians: np.ndarray) -> dict[str, tuple[float, float, float]]:
    """
    :return: model -> (intercept, rate, residual sum of squares of log steps); ``exp`` fits log steps against H
        (rate b: steps grow as e^{b H}), ``poly`` against log H (rate k: steps grow as H^k)
    """
    fits = {}
    for model, x in (("exp", horizons), ("poly", np.log(horizons))):
        design = np.column_stack([np.ones_like(x), x])
        coefficients, _, _, _ = np.linalg.lstsq(design, np.log(medians), rcond=None)
        residuals = np.log(medians) - design @ coefficients
        fits[model] = (float(coefficients[0]), float(coefficients[1]), float(residuals @ residuals))
    return fits


def steps_table(steps: dict[tuple[str, int], list[float]], methods: list[str], budget: int) -> list[str]:
    """:return: per method and H the median steps [min, max] and how many seeds opened the lock, as Markdown lines"""
    all_h = sorted({h for _, h in steps})
    lines = ["| method | " + " | ".join(f"H = {h}" for h in all_h) + " |", "| --- |" + " --- |" * len(all_h)]
    for method in methods:
        cells = []
        for h in all_h:
            values = np.array(steps.get((method, h), []))
            if values.size == 0:
                cells.append("not run")
                continue
            shown = [f">{budget}" if np.isinf(v) else f"{v:.0f}" for v in (np.median(values), values.min(), values.max())]
            cells.append(f"{shown[0]} [{shown[1]}, {shown[2]}] ({int(np.isfinite(values).sum())}/{values.size})")
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    return lines


def fit_table(
    steps: dict[tuple[str, int], list[float]], methods: list[str], censored: str
) -> tuple[list[str], dict[str, tuple[list[int], dict[str, tuple[float, float, float]]]]]:
    """
    :param censored: how censored seeds enter (:func:`medians`)
    :return: the fits as Markdown lines, and method -> (the H fitted, :func:`fit`'s result) for the methods fitted
    """
    lines = [
        "| method | H used | exponential: steps ~ e^(b H), b | RSS | polynomial: steps ~ H^k, k | RSS | better fit |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    fits = {}
    for method in methods:
        usable = medians(steps, method, censored)
        if len(usable) < 3:
            lines.append(f"| {method} | {sorted(usable)} | too few H opened by most seeds to fit | | | | |")
            continue
        fits[method] = (
            sorted(usable),
            fit(np.array(sorted(usable), dtype=float), np.array([usable[h] for h in sorted(usable)])),
        )
        (_, b, rss_exp), (_, k, rss_poly) = fits[method][1]["exp"], fits[method][1]["poly"]
        better = "exponential" if rss_exp < rss_poly else "polynomial"
        lines.append(f"| {method} | {sorted(usable)} | {b:.3f} | {rss_exp:.3f} | {k:.2f} | {rss_poly:.3f} | {better} |")
    return lines, fits


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("storage", type=Path)
    parser.add_argument("--threshold", type=float, default=0.9, help="success rate that counts as opened")
    parser.add_argument("--censored", choices=["inf", "drop"], default="inf", help="censored seeds: +inf or left out")
    args = parser.parse_args()
    steps, horizons, budget = steps_to_open(args.storage, args.threshold)
    methods = sorted({method for method, _ in steps})
    all_h = sorted(set(horizons.values()))

    table, fits = fit_table(steps, methods, args.censored)
    lines = [
        f"Environment steps until the learner alone first opens the lock (success >= {args.threshold}), median over "
        f"seeds [min, max]; '>{budget}' = never within the budget (censored). Sweep: {args.storage}",
        "",
        *steps_table(steps, methods, budget),
        "",
        f"Fits with the censored seeds {'as +inf' if args.censored == 'inf' else 'left out'}:",
        "",
        *table,
    ]
    report = "\n".join(lines) + "\n"
    (args.storage / "lock_theory.md").write_text(report)
    print(report)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(6, 4))
    for index, method in enumerate(methods):
        colour = f"C{index}"
        for h in all_h:
            values = np.array(steps.get((method, h), []))
            jitter = h + 0.15 * (index - len(methods) / 2)
            finite = values[np.isfinite(values)]
            axis.scatter([jitter] * finite.size, finite, color=colour, s=12, alpha=0.6)
            censored = values.size - finite.size
            if censored:
                axis.scatter([jitter] * censored, [budget] * censored, color=colour, marker="^", s=20, alpha=0.6)
        if method in fits:
            usable, model = fits[method]
            grid = np.linspace(min(usable), max(usable), 50)
            name = "exp" if model["exp"][2] < model["poly"][2] else "poly"
            intercept, rate, _ = model[name]
            axis.plot(grid, np.exp(intercept + rate * (grid if name == "exp" else np.log(grid))), color=colour, lw=1)
        axis.plot([], [], color=colour, marker="o", label=method)
    axis.axhline(budget, color="grey", lw=0.5, ls="--")
    axis.set_yscale("log")
    axis.set_xlabel("lock length H")
    axis.set_ylabel("env steps until the learner opens the lock")
    axis.set_title("Combination lock: triangles are censored at the budget")
    axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(args.storage / "lock_theory.png", dpi=120)


if __name__ == "__main__":
    main()
