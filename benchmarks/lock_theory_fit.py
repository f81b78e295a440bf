"""
Theorems 4.1 / 4.3 on the combination lock: from a finished (or partial) ``experiments/lock_theory.yml`` sweep, the
environment steps each method needed until the learner alone first opened the lock (success >= the threshold in one
evaluation), against the lock's length H, with exponential (log steps = a + b H) and polynomial
(log steps = a + k log H) fits per method.

Trials that never opened the lock are censored at the budget: they are drawn as such and left out of the fits, and a
method's fit uses only the H at which a majority of its seeds opened the lock (a median that is itself censored would
bend the fit towards the budget).

Run: ``python benchmarks/lock_theory_fit.py runs/lock_theory [--threshold 0.9]``; writes ``lock_theory.md`` and
``lock_theory.png`` into the sweep's folder and prints the table.
"""

import argparse
import json
from pathlib import Path

import numpy as np

from sb3_jsrl.sweep.report import load_scores


def steps_to_open(storage: Path, threshold: float) -> tuple[dict[tuple[str, int], list[float]], dict[str, int], int]:
    """
    :return: (method, H) -> steps per seed (``inf`` when censored), task -> H, and the budget
    """
    sweep = json.loads((storage / "sweep.json").read_text())
    horizons = {task: int(entry["env_kwargs"]["horizon"]) for task, entry in sweep["tasks"].items()}
    scores = load_scores(storage)
    steps: dict[tuple[str, int], list[float]] = {}
    for (task, method, _seed), curve in scores.sort_values("timestep").groupby(["task", "method", "seed"]):
        opened = curve[curve["success_rate"] >= threshold]
        steps.setdefault((method, horizons[task]), []).append(float(opened["timestep"].iloc[0]) if len(opened) else np.inf)
    return steps, horizons, int(sweep["budget"])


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("storage", type=Path)
    parser.add_argument("--threshold", type=float, default=0.9, help="success rate that counts as opened")
    args = parser.parse_args()
    steps, horizons, budget = steps_to_open(args.storage, args.threshold)
    methods = sorted({method for method, _ in steps})
    all_h = sorted(set(horizons.values()))

    lines = [
        f"Environment steps until the learner alone first opens the lock (success >= {args.threshold}), median over "
        f"seeds [min, max]; '>{budget}' = never within the budget (censored). Sweep: {args.storage}",
        "",
        "| method | " + " | ".join(f"H = {h}" for h in all_h) + " |",
        "| --- |" + " --- |" * len(all_h),
    ]
    for method in methods:
        cells = []
        for h in all_h:
            values = np.array(steps.get((method, h), []))
            if values.size == 0:
                cells.append("not run")
                continue
            opened = int(np.isfinite(values).sum())
            median = np.median(values)
            shown = f">{budget}" if np.isinf(median) else f"{median:.0f}"
            largest = f">{budget}" if np.isinf(values.max()) else f"{values.max():.0f}"
            smallest = f">{budget}" if np.isinf(values.min()) else f"{values.min():.0f}"
            cells.append(f"{shown} [{smallest}, {largest}] ({opened}/{values.size})")
        lines.append(f"| {method} | " + " | ".join(cells) + " |")

    lines += [
        "",
        "| method | H used | exponential: steps ~ e^(b H), b | RSS | polynomial: steps ~ H^k, k | RSS | better fit |",
    ]
    lines.append("| --- | --- | --- | --- | --- | --- | --- |")
    fits = {}
    for method in methods:
        usable = [h for h in all_h if (values := np.array(steps.get((method, h), []))).size and np.isfinite(np.median(values))]
        if len(usable) < 3:
            lines.append(f"| {method} | {usable} | too few H opened by most seeds to fit | | | | |")
            continue
        medians = np.array([np.median(steps[(method, h)]) for h in usable])
        fits[method] = (usable, fit(np.array(usable, dtype=float), medians))
        (_, b, rss_exp), (_, k, rss_poly) = fits[method][1]["exp"], fits[method][1]["poly"]
        better = "exponential" if rss_exp < rss_poly else "polynomial"
        lines.append(f"| {method} | {usable} | {b:.3f} | {rss_exp:.3f} | {k:.2f} | {rss_poly:.3f} | {better} |")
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
