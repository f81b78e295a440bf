"""``sb3-jsrl sweep report``: rliable's IQM with stratified bootstrap CIs, probability of improvement, performance
profiles and learning curves of a sweep's results, as report.md, scores.csv and PNGs in the sweep's storage."""

import contextlib
import io
import shlex
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_jsrl.sweep.curricula import curricula_csv, stage_table
from sb3_jsrl.sweep.records import Records, load_records, read_sweep
from sb3_jsrl.sweep.storage import ERROR, Storage, open_storage, trial_key

_SCORE_COLUMNS = ["task", "method", "seed", "timestep", "mean_return", "success_rate"]
_CURVE_REPS = 500  # per evaluation step: a curve costs n_evaluations bootstraps
_PROFILE_TAUS = 51
#: (line style, marker) per method in the curves: methods whose curves overlap stay apart
_CURVE_STYLES: list[tuple[Any, str]] = [
    ("-", "o"),
    ("--", "s"),
    (":", "^"),
    ("-.", "D"),
    ((0, (5, 1, 1, 1)), "v"),
    ((0, (1, 3)), "P"),
]
_CURVE_MARKERS = 8  # markers per curve, however many evaluations it has


def _scores_frame(results: dict[tuple[str, str, int], dict[str, Any]]) -> Any:
    """:return: the tidy scores of the accepted results, one row per trial and evaluation, trials in order"""
    import pandas as pd

    rows = [
        {
            "task": task,
            "method": method,
            "seed": seed,
            "timestep": timestep,
            "mean_return": mean_return,
            "success_rate": np.nan if success_rate is None else success_rate,
        }
        for (task, method, seed), result in sorted(results.items())
        for timestep, mean_return, success_rate in result["curve"]
    ]
    return pd.DataFrame(rows, columns=_SCORE_COLUMNS)


def _read_records(store: Storage) -> tuple[dict[str, Any] | None, Records]:
    record, spec = read_sweep(store) if store.exists("sweep.json") else (None, None)
    return record, load_records(store, record, spec)


def load_scores(storage: str | Path | Storage, strict: bool = False) -> Any:
    """
    :param storage: a sweep's results folder or object-store URI
    :param strict: raise if any result file is refused (default: leave it out, with a warning naming it)
    :return: a pandas DataFrame, one row per trial and evaluation: task, method, seed, timestep, mean_return,
        success_rate (NaN when the env reports none), of every result.json that passes the report's checks
        (:func:`~sb3_jsrl.sweep.records.check_result`)
    """
    _, records = _read_records(open_storage(storage))
    if records.refused:
        message = f"{len(records.refused)} refused: " + "; ".join(map(str, records.refused))
        if strict:
            raise ValueError(message)
        warnings.warn(message, stacklevel=2)
    return _scores_frame(records.results)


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

    try:
        scores = pd.read_csv(path, dtype={"task": str, "method": str})  # a task named "10" is a name, not a number
    except (OSError, ValueError, pd.errors.ParserError) as error:  # EmptyDataError is a ValueError
        raise ValueError(f"--earlier {path}: cannot be read as a sweep report's scores.csv ({error})") from None
    if list(scores.columns) != _SCORE_COLUMNS:
        raise ValueError(f"{path} has the columns {list(scores.columns)}, expected a sweep report's {_SCORE_COLUMNS}")
    for column, known in (("task", sweep["tasks"]), ("method", sweep["methods"])):
        unknown = sorted(set(scores[column]) - set(known))
        if unknown:
            raise ValueError(f"{path} has {column}s {unknown} that sweep {sweep['name']!r} does not have: {list(known)}")
    _check_earlier_values(scores, path)
    keys = zip(scores["task"], scores["method"], scores["seed"], strict=True)
    return scores[[key not in held for key in keys]]


def _check_earlier_values(scores: Any, path: str | Path) -> None:
    """:raises ValueError: naming the file and the line, for a value a sweep's scores.csv cannot hold, or a repeat"""

    def whole(value: Any) -> bool:
        return isinstance(value, (int, np.integer)) and not isinstance(value, bool) and bool(value >= 0)

    def finite(value: Any) -> bool:
        return isinstance(value, (int, float, np.number)) and not isinstance(value, bool) and bool(np.isfinite(value))

    def rate(value: Any) -> bool:
        return (finite(value) and 0 <= value <= 1) or (isinstance(value, float) and bool(np.isnan(value)))

    seen = set()
    for line, (task, method, seed, timestep, mean_return, success) in enumerate(scores.itertuples(index=False), start=2):
        problems = [
            f"{name} {value!r} is not {expected}"
            for name, value, holds, expected in (
                ("seed", seed, whole(seed), "a whole number >= 0"),
                ("timestep", timestep, whole(timestep), "a whole number >= 0"),
                ("mean_return", mean_return, finite(mean_return), "a finite number"),
                ("success_rate", success, rate(success), "blank or in [0, 1]"),
            )
            if not holds
        ]
        if (task, method, seed, timestep) in seen:
            problems.append(f"({task}, {method}, seed {seed}, timestep {timestep}) is on an earlier line too")
        if problems:
            raise ValueError(f"{path}, line {line}: {'; '.join(problems)}")
        seen.add((task, method, seed, timestep))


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
        with warnings.catch_warnings():
            # rliable passes arch a RandomState the old way; arch warns on every bootstrap.
            warnings.filterwarnings("ignore", message="random_state is deprecated", category=FutureWarning)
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


def _count_of(number: int, noun: str) -> str:
    """:return: ``"1 file"``, ``"2 files"``"""
    return f"{number} {noun}{'' if number == 1 else 's'}"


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


def curves_figure(scores: Any, task: str, methods: list[str], seed: int) -> Any:
    """
    :param scores: the tidy scores of the grid's seeds
    :param task: the task drawn
    :param methods: the sweep's methods, each with its own colour, line style and markers
    :param seed: the seed of the bootstraps
    :return: the matplotlib figure of the task's IQM learning curves with 95% CI bands
    """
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
        style, marker = _CURVE_STYLES[colour % len(_CURVE_STYLES)]
        axes.plot(
            steps,
            point[method],
            color=f"C{colour}",
            linestyle=style,
            marker=marker,
            markevery=max(1, len(steps) // _CURVE_MARKERS),
            markersize=4,
            label=f"{method} (n={curves.shape[0]})",
        )
        axes.fill_between(steps, interval[method][0], interval[method][1], color=f"C{colour}", alpha=0.2)
    axes.set(xlabel="environment steps", ylabel="IQM return, learner alone", title=f"{task}: IQM, 95% CI")
    axes.grid(alpha=0.3)
    if axes.lines:  # a task of a partial sweep may have no curve yet
        axes.legend()
    figure.tight_layout()
    return figure


def _profile_scores(normalised: Any, methods: list[str], tasks: list[str]) -> tuple[dict[str, np.ndarray], list[str], str]:
    """
    :return: each method's normalised final scores (seeds x tasks) on the seeds it finished on every task, a note
        per method, and why no profile can be drawn (empty when one can)
    """
    score_dict, notes = {}, []
    for method in methods:
        per_task = [_by_seed(normalised, task, method, "normalised") for task in tasks]
        seeds = sorted(set.intersection(*(set(scores) for scores in per_task)))
        if seeds:
            score_dict[method] = np.array([[scores[s] for scores in per_task] for s in seeds])
            notes.append(f"{method}: {len(seeds)} seeds")
    if not score_dict:
        lacking = [task for task in tasks if normalised[normalised["task"] == task].empty]
        where = f" (no trial of {', '.join(lacking)} yet)" if lacking else ""
        return {}, [], f"no method has finished a grid seed on every task{where}, so there is no run to profile"
    values = np.concatenate([scores.ravel() for scores in score_dict.values()])
    if np.all(values == values[0]):
        return (
            score_dict,
            notes,
            (f"every run's normalised final score is {values[0]:.3g}: each profile would be the same flat line"),
        )
    return score_dict, notes, ""


def _plot_profiles(score_dict: dict[str, np.ndarray], methods: list[str], reps: int) -> bytes:
    """
    :param score_dict: method -> normalised final scores, seeds x tasks
    :param methods: the sweep's methods, whose order gives each its colour and line style, as in the curves
    :param reps: bootstrap resamples
    :return: the PNG of rliable's performance profiles
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rliable import library, plot_utils

    taus = np.linspace(0.0, 1.0, _PROFILE_TAUS)
    with _seeded_global_rng(0):
        profiles, cis = library.create_performance_profile(score_dict, taus, reps=reps)
    index = {method: methods.index(method) for method in score_dict}
    colours = {method: f"C{index[method]}" for method in score_dict}
    styles = {method: _CURVE_STYLES[index[method] % len(_CURVE_STYLES)][0] for method in score_dict}
    figure, axes = plt.subplots(figsize=(6.5, 4), dpi=100)
    plot_utils.plot_performance_profiles(
        profiles,
        taus,
        performance_profile_cis=cis,
        colors=colours,
        linestyles=styles,
        xlabel=r"normalised final score $\tau$",
        ylabel=r"fraction of runs with score $> \tau$",
        labelsize="large",
        ticklabelsize="medium",
        ax=axes,
    )
    handles = [plt.Line2D([0], [0], color=colours[method], linestyle=styles[method]) for method in score_dict]
    axes.legend(handles=handles, labels=list(score_dict))
    figure.tight_layout()
    return _png(figure)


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


def write_report(
    storage: str | Path | Storage, reps: int = 2000, earlier: Sequence[str | Path] = (), strict: bool = False
) -> str:
    """
    Write ``report.md``, ``scores.csv``, ``curricula.csv``, ``curves_<task>.png`` and ``profiles.png`` into the
    sweep's storage. Works on a partial sweep: the report names the trials that are missing or failed. Every
    ``result.json`` is checked against its folder, the spec and itself (:func:`~sb3_jsrl.sweep.records.check_result`);
    a file that fails is left out and named with the reason.

    :param storage: a sweep's results folder or object-store URI (with the ``sweep.json`` that ``sweep run`` writes)
    :param reps: bootstrap resamples of each confidence interval
    :param earlier: ``scores.csv`` files of earlier reports of the same sweep (from a storage that is gone or on
        another machine): their trials that the storage does not hold are reported too, and counted as such
    :param strict: raise ``ValueError`` (and write nothing) if any file is refused
    :return: the text of report.md
    """
    return _write_report(open_storage(storage), reps, earlier, strict)


def _write_report(storage: Storage, reps: int, earlier: Sequence[str | Path], strict: bool) -> str:
    import pandas as pd

    sweep, spec_record = read_sweep(storage)
    records = load_records(storage, sweep, spec_record)
    if strict and records.refused:
        raise ValueError(
            f"--strict: {_count_of(len(records.refused), 'file')} of {storage.locate()} refused: "
            + "; ".join(map(str, records.refused))
        )
    scores = _scores_frame(records.results)
    origins = []
    for path in earlier:
        rows = _earlier_scores(path, sweep, _trial_keys(scores))
        trials = len(_trial_keys(rows))
        origins.append(f"{trials} from {path}")
        if trials:  # pandas deprecates concatenating an empty frame (a storage with no results yet)
            scores = rows.reset_index(drop=True) if scores.empty else pd.concat([scores, rows], ignore_index=True)
    storage.write("scores.csv", scores.to_csv(index=False))
    storage.write("curricula.csv", curricula_csv(records.states))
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
    if not records.configs_checked:
        lines += [
            "The trials' configs were not checked against the spec: this sweep.json (from sb3-jsrl before 0.2) "
            "does not record it; `sweep run` writes it anew.",
            "",
        ]
    if records.refused:
        lines += [
            f"Refused ({_count_of(len(records.refused), 'file')}, left out of this report; `--strict` makes this an "
            f"error):",
            "",
            *[f"- `{refusal.file}`: {refusal.reason}" for refusal in records.refused],
            "",
        ]
    if origins:
        lines += [f"Trials this storage does not hold, from earlier reports' scores: {'; '.join(origins)}.", ""]
    if missing:
        shown = ", ".join(missing[:20]) + (f" and {len(missing) - 20} more" if len(missing) > 20 else "")
        lines += [f"Missing ({len(missing)}): {shown}.", ""]
    if failed:
        lines += [f"Failed (see their error.txt): {', '.join(failed)}.", ""]
    seeds = list(sweep["seeds"])
    grid_scores = scores[scores["seed"].isin(seeds)]
    for task in tasks:
        lines += _task_section(table, task, methods, sweep["bases"], reps, seeds, sweep["tasks"][task].get("score_range"))
        lines += stage_table(task, records.results, records.states)
        storage.write(f"curves_{task}.png", _png(curves_figure(grid_scores, task, methods, seed=0)))
    lines += _profiles_section(storage, table[table["seed"].isin(seeds)], sweep, methods, tasks, reps)
    text = "\n".join(lines)
    storage.write("report.md", text)
    return text


def _profiles_section(
    storage: Storage, grid: Any, sweep: dict[str, Any], methods: list[str], tasks: list[str], reps: int
) -> list[str]:
    """Draw ``profiles.png`` (or remove an earlier one that no longer holds); :return: the report's lines about it"""
    lines = ["## Performance profiles over tasks", ""]
    if grid.empty:
        storage.remove("profiles.png")
        return [*lines, "No profile: no trial of the grid's seeds has finished yet.", ""]
    score_dict, notes, empty = _profile_scores(_normalised(grid, sweep), methods, tasks)
    if empty:
        storage.remove("profiles.png")
        return [*lines, f"No profile: {empty}.", ""]
    storage.write("profiles.png", _plot_profiles(score_dict, methods, reps))
    return [
        *lines,
        "![performance profiles](profiles.png)",
        "",
        f"Final scores normalised per task (by its score_range, else by the lowest and highest final score of "
        f"the task); each method on the seeds it finished on every task ({'; '.join(notes)}).",
        "",
    ]
