"""``sb3-jsrl sweep report``: rliable's IQM with stratified bootstrap CIs, probability of improvement, performance
profiles and learning curves of a sweep's results, as report.md, scores.csv and PNGs in the sweep's storage."""

import contextlib
import io
import json
import shlex
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_jsrl.sweep.storage import ERROR, RESULT, Storage, open_storage, read_result, trial_key

_SCORE_COLUMNS = ["task", "method", "seed", "timestep", "mean_return", "success_rate"]
_CURVE_REPS = 500  # per evaluation step: a curve costs n_evaluations bootstraps
_PROFILE_TAUS = 51


def load_scores(storage: str | Path | Storage) -> Any:
    """
    :param storage: a sweep's results folder or object-store URI
    :return: a pandas DataFrame, one row per trial and evaluation: task, method, seed, timestep, mean_return,
        success_rate (NaN when the env reports none)
    """
    import pandas as pd

    store = open_storage(storage)
    rows = []
    for key in store.find("trials", RESULT):
        result = read_result(store, key.rsplit("/", 1)[0])
        if result is None:
            continue
        for timestep, mean_return, success_rate in result["curve"]:
            rows.append(
                {
                    "task": result["task"],
                    "method": result["method"],
                    "seed": result["seed"],
                    "timestep": timestep,
                    "mean_return": mean_return,
                    "success_rate": np.nan if success_rate is None else success_rate,
                }
            )
    return pd.DataFrame(rows, columns=_SCORE_COLUMNS)


def _trial_keys(frame: Any) -> set[tuple[str, str, int]]:
    """:return: the (task, method, seed) of every trial with a row in ``frame``"""
    return set(zip(frame["task"], frame["method"], frame["seed"], strict=True))


def _earlier_scores(path: str | Path, sweep: dict[str, Any], held: set[tuple[str, str, int]]) -> Any:
    """
    :param path: the ``scores.csv`` of an earlier report of this sweep
    :param sweep: the sweep's record (``sweep.json``)
    :param held: the trials the storage holds, which take precedence over the file's
    :return: the file's rows of the trials the storage does not hold
    """
    import pandas as pd

    scores = pd.read_csv(path, dtype={"task": str, "method": str})  # a task named "10" is a name, not a number
    if list(scores.columns) != _SCORE_COLUMNS:
        raise ValueError(f"{path} has the columns {list(scores.columns)}, expected a sweep report's {_SCORE_COLUMNS}")
    for column, known in (("task", sweep["tasks"]), ("method", sweep["methods"])):
        unknown = sorted(set(scores[column]) - set(known))
        if unknown:
            raise ValueError(f"{path} has {column}s {unknown} that sweep {sweep['name']!r} does not have: {list(known)}")
    keys = zip(scores["task"], scores["method"], scores["seed"], strict=True)
    return scores[[key not in held for key in keys]]


@contextlib.contextmanager
def _seeded_global_rng(seed: int) -> Iterator[None]:
    """
    Seed numpy's global RNG for the block and give the caller's state back after it: rliable's stratified bootstraps
    draw their resamples with ``np.random.choice``, not from the ``random_state`` they are given, so without this an
    interval changed from one report to the next.
    """
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def _interval_estimates(scores: dict[str, Any], statistic: Any, reps: int, seed: int) -> tuple[Any, Any]:
    """:return: rliable's ``get_interval_estimates`` of ``scores``, the same in every report"""
    from rliable import library  # type: ignore[import-untyped]

    with _seeded_global_rng(seed):
        return library.get_interval_estimates(scores, statistic, reps=reps, random_state=np.random.RandomState(seed))


def _iqm(scores: np.ndarray) -> np.ndarray:
    from rliable import metrics  # type: ignore[import-untyped]

    return np.array([metrics.aggregate_iqm(scores)])


def _interval(scores: np.ndarray, reps: int, seed: int) -> tuple[float, float, float]:
    """:return: IQM and its 95% stratified bootstrap CI of ``scores`` (runs x tasks)"""
    point, interval = _interval_estimates({"x": scores}, _iqm, reps, seed)
    return float(point["x"][0]), float(interval["x"][0, 0]), float(interval["x"][1, 0])


def _improvement(x: np.ndarray, y: np.ndarray, reps: int, seed: int) -> tuple[float, float, float]:
    """:return: P(X > Y) and its CI for paired runs x tasks arrays"""
    from rliable import metrics

    point, interval = _interval_estimates({"p": (x, y)}, metrics.probability_of_improvement, reps, seed)
    low, high = np.ravel(interval["p"])
    return float(point["p"]), float(low), float(high)


def trial_scores(scores: Any) -> Any:
    """
    :param scores: the tidy scores (:func:`load_scores`)
    :return: one row per trial: task, method, seed, final (the last evaluation's mean return), auc (the mean return
        averaged over the evaluations, i.e. the normalised area under the curve) and final_success
    """
    grouped = scores.sort_values("timestep").groupby(["task", "method", "seed"], sort=False)
    table = grouped.agg(
        final=("mean_return", "last"), auc=("mean_return", "mean"), final_success=("success_rate", "last")
    ).reset_index()
    return table


def _format(value: tuple[float, float, float]) -> str:
    point, low, high = value
    return f"{point:.3g} [{low:.3g}, {high:.3g}]"


def prediction_interval(scores: np.ndarray, level: float = 0.95) -> tuple[float, float]:
    """
    :param scores: one score per seed, at least two
    :param level: the probability that a further seed's score falls in the interval
    :return: the interval a further seed's score falls in with probability ``level``, if the seeds' scores are
        normal draws (Student's t)
    """
    import scipy.stats

    scores = np.asarray(scores, dtype=float)
    if scores.ndim != 1 or len(scores) < 2:
        raise ValueError(f"a prediction interval needs a 1-d array of at least 2 seeds' scores, got shape {scores.shape}")
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level}")
    n = len(scores)
    half = scipy.stats.t.ppf((1 + level) / 2, n - 1) * scores.std(ddof=1) * np.sqrt(1 + 1 / n)
    return float(scores.mean() - half), float(scores.mean() + half)


def _prediction(scores: np.ndarray, score_range: Sequence[float] | None) -> tuple[float, float] | None:
    """:return: the 95% prediction interval of a further seed, clipped to the task's score_range; None below 2 seeds"""
    if len(scores) < 2:
        return None
    low, high = prediction_interval(scores)
    if score_range:
        low, high = max(low, score_range[0]), min(high, score_range[1])
    return low, high


def _place(score: float, interval: tuple[float, float] | None) -> str:
    """:return: where ``score`` lies against ``interval`` (``-`` for none: a cell of one grid seed has no prediction)"""
    if interval is None:
        return "-"
    low, high = interval
    return "below" if score < low else "above" if score > high else "inside"


def _normalised(table: Any, sweep: dict[str, Any]) -> Any:
    """Final scores mapped to [0, 1] per task: by the task's score_range, else by the lowest and highest final score."""
    table = table.copy()
    for task, rows in table.groupby("task"):
        score_range = sweep["tasks"].get(task, {}).get("score_range")
        low, high = score_range if score_range else (rows["final"].min(), rows["final"].max())
        span = high - low if high > low else 1.0
        table.loc[rows.index, "normalised"] = (rows["final"] - low) / span
    return table


def _by_seed(table: Any, task: str, method: str, column: str) -> dict[int, float]:
    """:return: ``column`` of a cell's trials in seed order (a bootstrap's resamples depend on the order of its data)"""
    rows = table[(table["task"] == task) & (table["method"] == method)].sort_values("seed")
    return dict(zip(rows["seed"].astype(int), rows[column].astype(float), strict=True))


def _png(figure: Any) -> bytes:
    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    plt.close(figure)
    return buffer.getvalue()


def _plot_curves(scores: Any, task: str, methods: list[str], seed: int) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.stats import trim_mean

    figure, axes = plt.subplots(figsize=(6, 3.5), dpi=100)
    for colour, method in enumerate(methods):
        rows = scores[(scores["task"] == task) & (scores["method"] == method)]
        if rows.empty:
            continue
        curves = rows.pivot_table(index="seed", columns="timestep", values="mean_return").dropna(axis=1)
        if curves.shape[1] == 0:
            continue
        data = curves.to_numpy()[:, None, :]  # runs x 1 task x evaluations

        def iqm_per_step(values: np.ndarray) -> np.ndarray:
            # rliable's aggregate_iqm (a 25% trimmed mean over runs x tasks) at every step in one call, not one per step.
            return trim_mean(values.reshape(-1, values.shape[-1]), proportiontocut=0.25, axis=0)

        point, interval = _interval_estimates({method: data}, iqm_per_step, _CURVE_REPS, seed)
        steps = curves.columns.to_numpy()
        axes.plot(steps, point[method], color=f"C{colour}", label=f"{method} (n={curves.shape[0]})")
        axes.fill_between(steps, interval[method][0], interval[method][1], color=f"C{colour}", alpha=0.2)
    axes.set(xlabel="environment steps", ylabel="IQM return, learner alone", title=f"{task}: IQM, 95% CI")
    axes.grid(alpha=0.3)
    if axes.lines:  # a task of a partial sweep may have no curve yet
        axes.legend()
    figure.tight_layout()
    return _png(figure)


def _plot_profiles(normalised: Any, methods: list[str], tasks: list[str], reps: int) -> tuple[bytes, list[str]]:
    """Performance profiles over tasks, each method on the seeds it finished on every task; :return: the PNG, the notes"""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rliable import library, plot_utils

    score_dict, notes = {}, []
    for method in methods:
        per_task = [_by_seed(normalised, task, method, "normalised") for task in tasks]
        seeds = sorted(set.intersection(*(set(scores) for scores in per_task)))
        if seeds:
            score_dict[method] = np.array([[scores[s] for scores in per_task] for s in seeds])
            notes.append(f"{method}: {len(seeds)} seeds")
    if not score_dict:
        return b"", []
    taus = np.linspace(0.0, 1.0, _PROFILE_TAUS)
    with _seeded_global_rng(0):
        profiles, cis = library.create_performance_profile(score_dict, taus, reps=reps)
    colours = {method: f"C{index}" for index, method in enumerate(score_dict)}
    figure, axes = plt.subplots(figsize=(6.5, 4), dpi=100)
    plot_utils.plot_performance_profiles(
        profiles,
        taus,
        performance_profile_cis=cis,
        colors=colours,
        xlabel=r"normalised final score $\tau$",
        ylabel=r"fraction of runs with score $> \tau$",
        labelsize="large",
        ticklabelsize="medium",
        ax=axes,
    )
    axes.legend(handles=[plt.Line2D([0], [0], color=colour) for colour in colours.values()], labels=list(colours))
    figure.tight_layout()
    return _png(figure), notes


def _status(storage: Storage, sweep: dict[str, Any], table: Any) -> tuple[list[str], list[str]]:
    """:return: the trials without a result, and those of them that failed"""
    done = _trial_keys(table)
    missing, failed = [], []
    for task in sweep["tasks"]:
        for method in sweep["methods"]:
            for seed in sweep["seeds"]:
                if (task, method, seed) not in done:
                    missing.append(f"{task}/{method}/seed_{seed}")
                    if storage.exists(f"{trial_key(task, method, seed)}/{ERROR}"):
                        failed.append(f"{task}/{method}/seed_{seed}")
    return missing, failed


def _mixed_guides(storage: Storage) -> list[str]:
    """
    :return: one line per cell whose trials ran behind guide files with different digests (``guide_sha256`` in
        their ``result.json``): its seeds are two batches, not one sample
    """
    digests: dict[tuple[str, str], dict[str, list[int]]] = {}
    for key in storage.find("trials", RESULT):
        result = read_result(storage, key.rsplit("/", 1)[0])
        if result is not None and result.get("guide_sha256"):
            cell = digests.setdefault((result["task"], result["method"]), {})
            cell.setdefault(result["guide_sha256"], []).append(int(result["seed"]))
    return [
        f"{task}/{method}: "
        + "; ".join(f"seeds {sorted(seeds)} behind {digest[:12]}" for digest, seeds in sorted(cell.items()))
        for (task, method), cell in sorted(digests.items())
        if len(cell) > 1
    ]


def _task_section(
    table: Any,
    task: str,
    methods: list[str],
    bases: dict[str, str | None],
    reps: int,
    seeds: Sequence[int],
    score_range: Sequence[float] | None = None,
) -> list[str]:
    """
    :param table: one row per trial (:func:`trial_scores`)
    :param seeds: the grid's seeds: the intervals are theirs; a trial with another seed is checked against them
    :param score_range: the task's score_range, which bounds the prediction intervals
    """
    grid, outside = table[table["seed"].isin(seeds)], table[~table["seed"].isin(seeds)]
    lines = [f"## {task}", "", f"![learning curves](curves_{task}.png)", ""]
    lines += [
        "| method | n seeds | final IQM [95% CI] | AUC IQM [95% CI] | final success (mean) | a further seed's final, AUC "
        "[95% prediction intervals] |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    # method -> score -> (its IQM's CI, its prediction interval)
    intervals: dict[str, dict[str, tuple[tuple[float, float], tuple[float, float] | None]]] = {}
    for index, method in enumerate(methods):
        finals = np.array(list(_by_seed(grid, task, method, "final").values()))
        if finals.size == 0:
            lines.append(f"| {method} | 0 | - | - | - | - |")
            continue
        aucs = np.array(list(_by_seed(grid, task, method, "auc").values()))
        final, auc = _interval(finals[:, None], reps, index), _interval(aucs[:, None], reps, index)
        predicted = {"final": _prediction(finals, score_range), "auc": _prediction(aucs, score_range)}
        intervals[method] = {"final": (final[1:], predicted["final"]), "auc": (auc[1:], predicted["auc"])}
        successes = [v for v in _by_seed(grid, task, method, "final_success").values() if not np.isnan(v)]
        success = f"{np.mean(successes):.2f}" if successes else "not reported"
        shown = [f"[{pair[0]:.3g}, {pair[1]:.3g}]" if pair else "-" for pair in predicted.values()]
        lines.append(f"| {method} | {finals.size} | {_format(final)} | {_format(auc)} | {success} | {', '.join(shown)} |")
    pairs = [(method, base) for method, base in bases.items() if base is not None and method in methods]
    if pairs:
        lines += [
            "",
            "| probability of improvement (final score) | n paired seeds | P(X > Y) [95% CI] |",
            "| --- | --- | --- |",
        ]
    for method, base in pairs:
        x, y = _by_seed(grid, task, method, "final"), _by_seed(grid, task, base, "final")
        paired = sorted(set(x) & set(y))
        if not paired:
            lines.append(f"| {method} over {base} | 0 | - |")
            continue
        value = _improvement(np.array([[x[s]] for s in paired]), np.array([[y[s]] for s in paired]), reps, 0)
        lines.append(f"| {method} over {base} | {len(paired)} | {_format(value)} |")
    return [*lines, "", *_outside_section(outside, task, methods, intervals)]


def _outside_section(
    outside: Any,
    task: str,
    methods: list[str],
    intervals: dict[str, dict[str, tuple[tuple[float, float], tuple[float, float] | None]]],
) -> list[str]:
    """:return: the trials with a seed outside the grid, each placed against its cell's intervals"""
    rows = [(method, outside[(outside["task"] == task) & (outside["method"] == method)]) for method in methods]
    rows = [(method, cell.sort_values("seed")) for method, cell in rows if not cell.empty]
    if not rows:
        return []
    lines = [
        "Seeds outside the grid, against the grid's intervals (the prediction interval is the one a further seed "
        "lands in 95% of the time; the IQM's narrows as seeds are added):",
        "",
        "| method | seed | final | against its IQM CI, prediction interval | AUC | against its IQM CI, prediction interval |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for method, cell in rows:
        for seed, final, auc in zip(cell["seed"], cell["final"], cell["auc"], strict=True):
            places = [
                ", ".join(_place(score, interval) for interval in intervals.get(method, {}).get(name, (None, None)))
                for name, score in (("final", final), ("auc", auc))
            ]
            lines.append(f"| {method} | {seed} | {final:.3g} | {places[0]} | {auc:.3g} | {places[1]} |")
    return [*lines, ""]


def write_report(storage: str | Path | Storage, reps: int = 2000, earlier: Sequence[str | Path] = ()) -> str:
    """
    Write ``report.md``, ``scores.csv``, ``curves_<task>.png`` and ``profiles.png`` into the sweep's storage. Works on
    a partial sweep: the report names the trials that are missing or failed.

    :param storage: a sweep's results folder or object-store URI (with the ``sweep.json`` that ``sweep run`` writes)
    :param reps: bootstrap resamples of each confidence interval
    :param earlier: ``scores.csv`` files of earlier reports of the same sweep (from a storage that is gone or on
        another machine): their trials that the storage does not hold are reported too, and counted as such
    :return: the text of report.md
    """
    with warnings.catch_warnings():
        # rliable passes arch a RandomState the old way; arch warns on every bootstrap.
        warnings.filterwarnings("ignore", message="random_state is deprecated", category=FutureWarning)
        return _write_report(open_storage(storage), reps, earlier)


def _write_report(storage: Storage, reps: int, earlier: Sequence[str | Path]) -> str:
    import pandas as pd

    record = storage.read_text("sweep.json")
    if record is None:
        raise FileNotFoundError(
            f"{storage.locate('sweep.json')} does not exist: is {storage.locate()} the --storage of a sweep run?"
        )
    sweep = json.loads(record)
    scores = load_scores(storage)
    origins = []
    for path in earlier:
        rows = _earlier_scores(path, sweep, _trial_keys(scores))
        trials = len(_trial_keys(rows))
        origins.append(f"{trials} from {path}")
        if trials:  # pandas deprecates concatenating an empty frame (a storage with no results yet)
            scores = rows.reset_index(drop=True) if scores.empty else pd.concat([scores, rows], ignore_index=True)
    storage.write("scores.csv", scores.to_csv(index=False))
    methods, tasks = list(sweep["methods"]), list(sweep["tasks"])
    table = trial_scores(scores) if not scores.empty else scores.assign(final=[], auc=[], final_success=[])
    missing, failed = _status(storage, sweep, table)
    total = len(tasks) * len(methods) * len(sweep["seeds"])
    spec, quoted = shlex.quote(sweep["spec_path"] or "SPEC.yml"), shlex.quote(storage.location)
    earlier_options = "".join(f" --earlier {shlex.quote(str(path))}" for path in earlier)
    lines = [
        f"# Sweep {sweep['name']}",
        "",
        f"{total - len(missing)}/{total} trials complete; budget {sweep['budget']} environment steps (guide steps "
        f"included); the learner alone, deterministic, evaluated every {sweep['eval']['freq']} steps on "
        f"{sweep['eval']['episodes']} episodes. Scores: final = the last evaluation's mean return, AUC = the mean return "
        f"over all evaluations. IQM with 95% stratified bootstrap CIs ({reps} resamples, rliable).",
        "",
        f"Run: `sb3-jsrl sweep run {spec} --storage {quoted}`; one trial: "
        f"`sb3-jsrl sweep trial {spec} --task TASK --method METHOD --seed SEED --storage {quoted}`; "
        f"this report: `sb3-jsrl sweep report {quoted}{earlier_options}`.",
        "",
    ]
    if origins:
        lines += [f"Trials this storage does not hold, from earlier reports' scores: {'; '.join(origins)}.", ""]
    if missing:
        shown = ", ".join(missing[:20]) + (f" and {len(missing) - 20} more" if len(missing) > 20 else "")
        lines += [f"Missing ({len(missing)}): {shown}.", ""]
    if failed:
        lines += [f"Failed (see their error.txt): {', '.join(failed)}.", ""]
    mixed = _mixed_guides(storage)
    if mixed:
        lines += [
            "Cells whose seeds ran behind different guide files (SHA-256 of the file):",
            "",
            *(f"- {m}" for m in mixed),
            "",
        ]
    seeds = list(sweep["seeds"])
    grid_scores = scores[scores["seed"].isin(seeds)]
    for task in tasks:
        lines += _task_section(table, task, methods, sweep["bases"], reps, seeds, sweep["tasks"][task].get("score_range"))
        storage.write(f"curves_{task}.png", _plot_curves(grid_scores, task, methods, seed=0))
    grid = table[table["seed"].isin(seeds)]
    if not grid.empty:
        profiles, notes = _plot_profiles(_normalised(grid, sweep), methods, tasks, reps)
        if notes:
            storage.write("profiles.png", profiles)
            lines += [
                "## Performance profiles over tasks",
                "",
                "![performance profiles](profiles.png)",
                "",
                f"Final scores normalised per task (by its score_range, else by the lowest and highest final score of "
                f"the task); each method on the seeds it finished on every task ({'; '.join(notes)}).",
                "",
            ]
    text = "\n".join(lines)
    storage.write("report.md", text)
    return text
