"""
The stage rules under evaluation noise, simulated: no training, the pair's per-episode outcomes drawn from known
distributions, each rule judging them one evaluation at a time exactly as the callback feeds it.

- power: a pair exactly as good as the guide; the share of runs that reach the last of ``--stages`` stages within
  ``--evaluations`` evaluations;
- specificity: from stage ``--drop-stage`` on, the pair's success falls to a third of the guide's (for Gaussian
  returns, its mean falls by ``--drop-sd`` of the guide's standard deviations); the share of the runs that reached
  that stage which hold there (nothing after it passes) for the rest of the evaluations.

Proportions with 95% Wilson intervals over ``--runs`` runs, seeds fixed. Run:
``python benchmarks/stage_rules.py --output benchmarks/results/stage_rules.md`` (writes the Markdown table there and
prints it; docs/benchmarks.md shows that file). ``--noise`` prints the figures of DESIGN.md's "why the curriculum
stalls" instead.
"""

import argparse
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from final_success import wilson_interval

from sb3_jsrl.common.stage_rules import MovingAverageRule, SequentialTestRule, StageRule


@dataclass(frozen=True)
class Outcomes:
    """One kind of per-episode outcome: success coins of rate ``p``, or Gaussian returns."""

    label: str
    draw: Callable[[np.random.Generator, float, int], np.ndarray]  # (rng, drop in [0, 1), size) -> returns
    drop_label: str


def bernoulli(p: float) -> Outcomes:
    """:return: success coins of rate ``p``; the dropped pair's rate is ``p / 3``"""
    return Outcomes(
        f"success {p:g}",
        lambda rng, dropped, size: (rng.random(size) < (p / 3 if dropped else p)).astype(np.float64),
        f"{p / 3:.3g}",
    )


def gaussian(mean: float, sd: float, drop_sd: float) -> Outcomes:
    """:return: Gaussian returns; the dropped pair's mean is ``drop_sd`` standard deviations lower"""
    return Outcomes(
        f"N({mean:g}, {sd:g}²)",
        lambda rng, dropped, size: rng.normal(mean - (drop_sd * sd if dropped else 0.0), sd, size),
        f"mean {mean - drop_sd * sd:.4g}",
    )


RULES: dict[str, Callable[[], StageRule]] = {
    "SequentialTestRule() (default)": SequentialTestRule,
    "MovingAverageRule(3, 0.05)": lambda: MovingAverageRule(window=3, tolerance=0.05),
    "MovingAverageRule(3, 0.05, per_stage_window=True) (0.1)": lambda: MovingAverageRule(3, 0.05, per_stage_window=True),
}


def run_once(
    rule: StageRule,
    outcomes: Outcomes,
    rng: np.random.Generator,
    drop_stage: int | None,
    n_stages: int,
    n_evaluations: int,
    n_eval_episodes: int,
    n_guide_episodes: int,
) -> tuple[int, bool]:
    """
    :return: the last stage reached, and whether the run reached ``drop_stage`` (always True without a drop)
    """
    rule.start(outcomes.draw(rng, False, n_guide_episodes))
    stage = 0
    for _ in range(n_evaluations):
        if stage == n_stages - 1:
            break
        dropped = drop_stage is not None and stage >= drop_stage
        if rule.judge(outcomes.draw(rng, dropped, n_eval_episodes)).passed:
            stage += 1
    return stage, drop_stage is None or stage >= drop_stage


@dataclass
class Proportion:
    """A share of runs with its 95% Wilson interval."""

    successes: int
    n: int

    @property
    def value(self) -> float:
        """:return: the share (nan over no run)"""
        return self.successes / self.n if self.n else math.nan

    def __str__(self) -> str:
        if self.n == 0:
            return "no run"
        low, high = wilson_interval(self.successes, self.n)
        return f"{self.value:.3f} [{low:.3f}, {high:.3f}]"


def power(factory: Callable[[], StageRule], outcomes: Outcomes, seed: int, args: argparse.Namespace) -> Proportion:
    """:return: the share of runs in which a pair as good as the guide reaches the last stage"""
    rng = np.random.default_rng(seed)
    reached = 0
    for _ in range(args.runs):
        stage, _ = run_once(factory(), outcomes, rng, None, args.stages, args.evaluations, args.episodes, args.guide_episodes)
        reached += stage == args.stages - 1
    return Proportion(reached, args.runs)


def specificity(factory: Callable[[], StageRule], outcomes: Outcomes, seed: int, args: argparse.Namespace) -> Proportion:
    """:return: the share of the runs reaching the dropped stage that hold there"""
    rng = np.random.default_rng(seed)
    held = reached = 0
    for _ in range(args.runs):
        stage, at_drop = run_once(
            factory(), outcomes, rng, args.drop_stage, args.stages, args.evaluations, args.episodes, args.guide_episodes
        )
        reached += at_drop
        held += at_drop and stage == args.drop_stage
    return Proportion(held, reached)


def outcome_kinds(args: argparse.Namespace) -> list[Outcomes]:
    """:return: the success rates of ``--rates`` and the Gaussian returns the table covers"""
    kinds = [bernoulli(p) for p in args.rates]
    kinds += [gaussian(mean, sd, args.drop_sd) for mean, sd in ((1.0, 1.0), (-100.0, 20.0), (200.0, 50.0))]
    return kinds


def table(args: argparse.Namespace) -> str:
    """:return: the Markdown table, one row per outcome kind, power and specificity per rule"""
    rules = dict(RULES)
    chosen = {key: getattr(args, key) for key in ("worse", "alpha", "beta", "worse_sd") if getattr(args, key) is not None}
    if chosen:  # another setting of the sequential test, in place of the default's column
        del rules["SequentialTestRule() (default)"]
        name = "SequentialTestRule(" + ", ".join(f"{key}={value:g}" for key, value in chosen.items()) + ")"
        rules = {name: lambda: SequentialTestRule(**chosen), **rules}
    rules = {name: factory for name, factory in rules.items() if args.rule is None or args.rule in name}
    header = ["outcomes", "dropped pair"] + [f"{what}: {name}" for name in rules for what in ("power", "specificity")]
    lines = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    for index, outcomes in enumerate(outcome_kinds(args)):
        cells = [outcomes.label, outcomes.drop_label]
        for factory in rules.values():
            cells += [str(power(factory, outcomes, args.seed + index, args))]
            cells += [str(specificity(factory, outcomes, args.seed + 1000 + index, args))]
        lines.append("| " + " | ".join(cells) + " |")
        print(lines[-1], file=sys.stderr, flush=True)
    return "\n".join(lines) + "\n"


def noise_figures(args: argparse.Namespace) -> str:
    """
    :return: DESIGN.md's figures for the paper's rule at a success rate of 0.27: one evaluation's and one window's
        standard error, how often a stage exactly as good as the best fails a window, and how far an unchanged
        pair's best ratchets up in 20 evaluations
    """
    p, n, window = 0.27, args.episodes, 3
    rng = np.random.default_rng(args.seed)
    lines = [
        f"success {p}, {n} episodes per evaluation: one evaluation's standard error {math.sqrt(p * (1 - p) / n):.3f}, "
        f"a {window}-evaluation window's {math.sqrt(p * (1 - p) / (n * window)):.3f}; the 5% tolerance is {0.05 * p:.4f}"
    ]
    for rate in (0.27, 0.7, 0.8):
        windows = rng.binomial(n * window, rate, 100_000) / (n * window)
        lines.append(f"a window exactly as good as the best ({rate}) fails best - 5%: {np.mean(windows < 0.95 * rate):.2f}")
    bests = []
    for _ in range(2000):
        rule = MovingAverageRule(window, 0.05, per_stage_window=False, best_from_guide=False)
        rule.start(None)
        for _ in range(20):
            rule.judge((rng.random(n) < p).astype(float))
        bests.append(rule.best)
    lines.append(
        f"an unchanged pair's best after 20 evaluations (window over all evaluations, from the first full window, 2000 runs):"
        f" mean {np.mean(bests):.3f}, median {np.median(bests):.3f} (truth {p})"
    )
    episodes = p * (1 - p) / (0.05 * p) ** 2
    lines.append(
        f"episodes for a 5% relative difference at {p} to be one standard error: {episodes:.0f}; "
        f"1.645 standard errors (one-sided 95%): {1.645**2 * episodes:.0f}"
    )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=1000, help="simulated runs per cell")
    parser.add_argument("--stages", type=int, default=10)
    parser.add_argument("--evaluations", type=int, default=60, help="evaluations per run")
    parser.add_argument("--episodes", type=int, default=10, help="episodes per evaluation")
    parser.add_argument("--guide-episodes", type=int, default=100, help="episodes that measured the guide")
    parser.add_argument("--drop-stage", type=int, default=0, help="the stage from which the pair is worse")
    parser.add_argument("--drop-sd", type=float, default=2 / 3, help="Gaussian returns: the drop, in the guide's sds")
    parser.add_argument("--rates", type=float, nargs="+", default=[0.1, 0.2, 0.27, 0.5, 0.7, 0.8, 0.9, 0.95])
    parser.add_argument("--rule", help="only the rules whose name contains this")
    for key in ("worse", "alpha", "beta", "worse-sd"):
        parser.add_argument(f"--{key}", type=float, help=f"the sequential test's {key} instead of its default")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--output", type=Path, help="write the Markdown table (or the noise figures) here")
    parser.add_argument("--noise", action="store_true", help="print DESIGN.md's figures on the paper's rule")
    args = parser.parse_args()
    text = noise_figures(args) if args.noise else table(args)
    if args.output is not None:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
