"""The ``sb3-jsrl`` command: ``collect`` (roll a policy into a Minari dataset), ``bc`` (train a BC guide from one),
``pointmaze`` (generate PointMaze data), ``inspect`` (a saved run's curriculum), ``iql`` and ``sweep``. Each subcommand
is one ``add`` function in ``SUBCOMMANDS``, so others can be added."""

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym

from sb3_jsrl.iql.cli import add_iql_subcommand
from sb3_jsrl.sweep.cli import add_sweep_subcommand

# torch and SB3 are imported by the subcommand that runs, not here: `sb3-jsrl --help` and `--version` stay fast.

# Failures of the user's input or installation (gymnasium's for unknown env ids, ImportError for `module:Id` and
# missing extras, OSError for files), reported in one line; anything else is a bug and keeps its traceback.
_EXPECTED_ERRORS = (ValueError, TypeError, OSError, ImportError, gym.error.Error)


def _json_object(text: str) -> dict[str, Any]:
    value = json.loads(text)
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object, got {text!r}")
    return value


def _add_collect(subparsers: Any) -> None:
    parser = subparsers.add_parser("collect", help="roll a policy in an env into a Minari dataset")
    parser.add_argument("--env", required=True, help="gymnasium env id (module:Id imports the module first)")
    parser.add_argument(
        "--policy", required=True, help="random | expert | bc:path/to/guide.pt | ALGO:path/model.zip (e.g. sac:model.zip)"
    )
    size = parser.add_mutually_exclusive_group(required=True)
    size.add_argument("--episodes", type=int, help="number of episodes")
    size.add_argument("--transitions", type=int, help="or an exact number of transitions")
    parser.add_argument("--dataset-id", required=True, help="id of the new dataset, namespace/name-vN")
    parser.add_argument("--seed", type=int, default=0, help="episode i is reset with seed + i")
    parser.add_argument("--env-kwargs", type=_json_object, default={}, help="JSON object of gymnasium.make kwargs")
    parser.add_argument("--record-infos", action="store_true", help="also store the step infos")
    parser.add_argument(
        "--trusted", action="store_true", help="load an ALGO:model.zip policy with SB3's load, which runs code from the file"
    )
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.set_defaults(run=_run_collect)


def _run_collect(args: argparse.Namespace) -> None:
    from sb3_jsrl.data import collect_dataset

    dataset = collect_dataset(
        args.env,
        args.policy,
        args.episodes,
        args.dataset_id,
        seed=args.seed,
        progress_bar=not args.no_progress,
        n_transitions=args.transitions,
        env_kwargs=args.env_kwargs,
        record_infos=args.record_infos,
        trusted=args.trusted,
    )
    print(f"wrote {dataset.id}: {dataset.total_episodes} episodes, {dataset.total_steps} transitions")


def _add_bc(subparsers: Any) -> None:
    parser = subparsers.add_parser("bc", help="train a behavioural-cloning guide from a Minari dataset")
    parser.add_argument("--dataset", required=True, help="local Minari dataset id (MINARI_DATASETS_PATH honoured)")
    size = parser.add_mutually_exclusive_group()
    size.add_argument("--episodes", type=int, help="train on this many episodes drawn at random")
    size.add_argument("--transitions", type=int, help="or on this many transitions drawn at random")
    parser.add_argument("--out", required=True, help="where to save the guide (e.g. guide.pt)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--net-arch", type=int, nargs="*", default=[256, 256], help="hidden layer sizes")
    parser.add_argument("--epochs", type=int, default=200, help="maximum number of epochs")
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--learning-rate", type=float, default=1e-3)
    parser.add_argument("--validation-fraction", type=float, default=0.1)
    parser.add_argument("--patience", type=int, default=20, help="early stopping patience in epochs")
    parser.add_argument("--eval-env", help="gymnasium env id to evaluate the guide in (module:Id imports the module first)")
    parser.add_argument("--eval-env-kwargs", type=_json_object, default={}, help="JSON object of gymnasium.make kwargs")
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.set_defaults(run=_run_bc)


#: Fewer validation transitions than this judge the fit poorly: ``sb3-jsrl bc`` then prints a hint.
MIN_VALIDATION_TRANSITIONS = 100


def bc_data_hint(facts: dict[str, Any]) -> str | None:
    """
    :param facts: a trained guide's ``training`` facts
    :return: a hint when the validation split says the data are too few (best epoch 0, or a tiny split), else ``None``
    """
    reasons = []
    if facts["best_epoch"] == 0:
        reasons.append("the validation loss was lowest after the first epoch, so later epochs only fitted the training data")
    if 0 < facts["n_validation"] < MIN_VALIDATION_TRANSITIONS:
        reasons.append(f"the validation split holds only {facts['n_validation']} transitions")
    if not reasons:
        return None
    return (
        f"hint: {'; '.join(reasons)}: likely too few demonstrations ({facts['n_episodes']} episodes, "
        f"{facts['n_transitions']} transitions). Collect more (sb3-jsrl collect --episodes ...), or train on all of "
        "them for a fixed number of epochs with --validation-fraction 0 --epochs N."
    )


def _run_bc(args: argparse.Namespace) -> None:
    from sb3_jsrl.bc import train_bc

    guide = train_bc(
        args.dataset,
        n_episodes=args.episodes,
        n_transitions=args.transitions,
        seed=args.seed,
        net_arch=args.net_arch,
        learning_rate=args.learning_rate,
        batch_size=args.batch_size,
        n_epochs=args.epochs,
        validation_fraction=args.validation_fraction,
        patience=args.patience,
        progress_bar=not args.no_progress,
    )
    guide.save(args.out)
    facts = guide.training
    print(
        f"trained on {facts['n_train']} transitions ({facts['n_episodes']} episodes of {facts['dataset_id']}), "
        f"{len(guide.train_losses)} epochs; final train loss {guide.train_losses[-1]:.6g}"
    )
    if guide.validation_losses:
        print(f"validation loss {facts['best_validation_loss']:.6g} (best epoch {facts['best_epoch']})")
        hint = bc_data_hint(facts)
        if hint is not None:
            print(hint)
    else:
        print("validation loss: none (no validation split)")
    print(f"saved the guide to {args.out}")
    if args.eval_env:
        from sb3_jsrl.common.evaluation import evaluation_line

        print(evaluation_line(guide, args.eval_env, args.eval_env_kwargs, args.eval_episodes, args.seed))


def _add_pointmaze(subparsers: Any) -> None:
    parser = subparsers.add_parser("pointmaze", help="generate a PointMaze dataset with the BFS + PD expert")
    parser.add_argument("--maze", choices=["umaze", "medium", "large"], default="medium")
    parser.add_argument("--transitions", type=int, default=10_000, help="dataset size (e.g. 1000, 10000, 100000)")
    parser.add_argument("--noise", type=float, default=0.0, help="std of Gaussian action noise")
    parser.add_argument("--random-action-probability", type=float, default=0.0, help="chance of a random action")
    parser.add_argument("--dataset-id", required=True, help="e.g. jsrl/pointmaze-medium/expert-v0")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.set_defaults(run=_run_pointmaze)


def _run_pointmaze(args: argparse.Namespace) -> None:
    from sb3_jsrl.data.pointmaze import generate_pointmaze_dataset

    dataset = generate_pointmaze_dataset(
        args.dataset_id,
        maze=args.maze,
        n_transitions=args.transitions,
        noise=args.noise,
        random_action_probability=args.random_action_probability,
        seed=args.seed,
        progress_bar=not args.no_progress,
    )
    print(f"wrote {dataset.id}: {dataset.total_episodes} episodes, {dataset.total_steps} transitions")


def _add_inspect(subparsers: Any) -> None:
    parser = subparsers.add_parser("inspect", help="print the JSRL curriculum saved in a model .zip (nothing is unpickled)")
    parser.add_argument("model", help="a model saved after learn() with JSRLCallback (model.zip)")
    parser.add_argument("--plot", help="also draw the stage horizon and the evaluations against steps into this PNG")
    parser.set_defaults(run=_run_inspect)


def read_jsrl_state(path: str) -> tuple[dict[str, Any], int | None]:
    """
    Read a saved model's ``jsrl_state`` with ``zipfile`` and ``json`` only: SB3 stores JSON-safe attributes as plain
    JSON in the zip's ``data`` member, so nothing is unpickled and no code from the file runs.

    :param path: the model ``.zip``
    :return: the ``jsrl_state`` (checked, in the current form) and the model's ``num_timesteps`` (``None`` if absent)
    :raise ValueError: when the file is no SB3 model or holds no JSRL state, or one edited into nonsense
    """
    import zipfile

    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError) as error:
        raise ValueError(f"{path} is not a Stable-Baselines3 model .zip with a JSON 'data' member ({error})") from error
    state = data.get("jsrl_state")
    if not isinstance(state, dict) or not isinstance(state.get("curriculum"), dict):
        raise ValueError(f"{path} holds no jsrl_state: it was not trained with JSRLCallback (or saved before learn ended)")
    timesteps = data.get("num_timesteps")
    from sb3_jsrl.common.jsrl_state import check_jsrl_state

    try:
        state = check_jsrl_state(state)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from error
    return state, timesteps if isinstance(timesteps, int) else None


def _run_inspect(args: argparse.Namespace) -> None:
    from sb3_jsrl.common.jsrl_state import passed_stages, saved_schedule

    state, timesteps = read_jsrl_state(args.model)
    curriculum = state["curriculum"]
    horizons, stage, evaluations = curriculum["horizons"], curriculum["stage"], curriculum.get("evaluations", [])
    at = "" if timesteps is None else f", saved at {timesteps} steps"
    print(f"{args.model}: JSRL strategy {state.get('strategy')}{at}")
    now = f"stage horizons {horizons}; now stage {stage} (h = {horizons[stage]}); " if horizons else ""
    print(f"{now}{saved_schedule(state).describe()}")
    listed = ", ".join(f"stage {s} (h = {horizons[s]}) at {step}" for s, step in passed_stages(curriculum))
    print(f"passed: {listed or 'none'}")
    print(f"{len(evaluations)} evaluations (steps, stage, h, mean return):")
    for evaluation in evaluations:
        horizon = evaluation.get("horizon", horizons[evaluation["stage"]])
        print(f"  {evaluation['timestep']:>8} {evaluation['stage']:>3} {horizon:>5} {evaluation['mean_return']:.4g}")
    if args.plot:
        plot_curriculum(state, args.plot, title=args.model)
        print(f"wrote {args.plot}")


@dataclass
class TracePoint:
    """One evaluation as ``sb3-jsrl inspect --plot`` draws it."""

    timestep: int
    #: the stage judged, and the guide horizon in force after the evaluation (lower when it passed the stage)
    stage: int
    horizon_after: int
    mean_return: float
    #: what the stage rule compared, and the value it had to reach (nan while it has too few evaluations)
    statistic: float
    target: float
    passed: bool


def _guide_return(state: dict[str, Any]) -> float | None:
    measurement = state.get("guide_measurement")
    return measurement.get("mean_return") if isinstance(measurement, dict) else None


def curriculum_trace(state: dict[str, Any]) -> list[TracePoint]:
    """
    :param state: a checked ``jsrl_state`` (:func:`~sb3_jsrl.common.jsrl_state.check_jsrl_state`); evaluations that
        carry their ``statistic``, ``target`` and ``passed`` are drawn as saved, 0.1's (which carry none) are judged
        again by 0.1's rule (the paper's, with a per-stage window) at their saved stages
    :return: one point per evaluation
    """
    from sb3_jsrl.common.stage_rules import MovingAverageRule, StageVerdict

    curriculum = state["curriculum"]
    horizons = list(curriculum["horizons"])
    evaluations = list(curriculum.get("evaluations", []))
    stages_after = [e["stage"] for e in evaluations[1:]] + [int(curriculum["stage"])]
    if evaluations and all(key in evaluations[0] for key in ("statistic", "target", "passed")):
        return [
            TracePoint(e["timestep"], e["stage"], horizons[after], e["mean_return"], e["statistic"], e["target"], e["passed"])
            for e, after in zip(evaluations, stages_after, strict=True)
        ]

    def judge_again(best: float | None) -> tuple[list[StageVerdict], float]:
        rule = MovingAverageRule(
            curriculum["window"], curriculum["tolerance"], curriculum.get("threshold"), per_stage_window=True
        )
        rule.start(None if best is None else [best])
        verdicts, stage = [], None
        for evaluation in evaluations:
            if evaluation["stage"] != stage:  # the run's stages, not the replay's: it gives only what the rule compared
                rule.means, stage = [], evaluation["stage"]
            verdicts.append(rule.judge([evaluation["mean_return"]]))
        return verdicts, rule.best

    # 0.1 saved no guide return: the best started from it when the saved best exceeds every replayed moving average.
    guide_return = _guide_return(state)
    verdicts, replayed_best = judge_again(guide_return)
    saved_best = curriculum.get("best_moving_average")
    if guide_return is None and saved_best is not None and saved_best > replayed_best:
        verdicts, _ = judge_again(saved_best)
    return [
        TracePoint(e["timestep"], e["stage"], horizons[after], e["mean_return"], v.statistic, v.target, after > e["stage"])
        for e, after, v in zip(evaluations, stages_after, verdicts, strict=True)
    ]


def rule_label(rule: dict[str, Any]) -> str:
    """
    :param rule: a saved stage rule's state (``jsrl_state["schedule"]["rule"]``)
    :return: what the stage rule's target line is, naming its tolerance or its test
    """
    if rule["name"] == "sequential_test":
        return f"target: the sequential test's pass bound (error rates alpha {rule['alpha']:g}, beta {rule['beta']:g})"
    if rule.get("threshold") is not None:
        return f"target: the threshold {rule['threshold']:.4g}"
    return f"target: best moving average - {rule['tolerance']:.0%} of |best|"


def plot_curriculum(state: dict[str, Any], path: str, title: str) -> list[str]:
    """
    Draw the guide horizon over the evaluations (dropping at the evaluation that passed a stage) above the
    evaluations' mean returns, and the stage rule's statistic against its target (beside the returns for the paper's
    rule, in a panel of their own for a test, whose statistic is not a return).

    :param state: a run's ``jsrl_state`` (``model.jsrl_state``, or what ``sb3-jsrl inspect`` read)
    :param path: the PNG to write (written whole or not at all)
    :param title: the figure's title
    :return: the legend's labels
    """
    import os
    import tempfile

    from sb3_jsrl.common.extensions import install_hint

    try:
        import matplotlib
    except ModuleNotFoundError as error:
        raise ModuleNotFoundError(f"--plot needs matplotlib, the 'bench' extra: {install_hint('bench')}") from error
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    from sb3_jsrl.common.jsrl_state import check_jsrl_state

    state = check_jsrl_state(state)
    rule = state["schedule"].get("rule")
    trace = curriculum_trace(state)
    steps = [point.timestep for point in trace]
    paper_rule = rule is not None and rule["name"] == "moving_average"
    rows = 2 if rule is None or paper_rule else 3
    figure, axes = plt.subplots(rows, 1, sharex=True, figsize=(7, 2.5 * rows), dpi=100)
    horizon_axes, return_axes = axes[0], axes[1]
    # From the run's start at the first evaluation's stage: the drop at a passing evaluation shows from the first one on.
    first = [(0, state["curriculum"]["horizons"][trace[0].stage])] if trace and state["curriculum"]["horizons"] else []
    horizon_steps = [step for step, _ in first] + steps
    horizon_values = [h for _, h in first] + [point.horizon_after for point in trace]
    horizon_axes.step(horizon_steps, horizon_values, where="post", color="C0", label="guide horizon h")
    passes = [point for point in trace if point.passed]
    horizon_axes.plot(
        [p.timestep for p in passes], [p.horizon_after for p in passes], "v", color="C0", label="a stage passed here"
    )
    horizon_axes.yaxis.set_major_locator(MaxNLocator(integer=True))
    horizon_axes.set(ylabel="guide horizon h (steps)", title=title)
    return_axes.plot(steps, [p.mean_return for p in trace], "o", color="C1", fillstyle="none", label="evaluation mean return")
    return_axes.set(ylabel="return")
    if rule is not None:
        rule_axes = return_axes if paper_rule else axes[2]
        statistic = "moving average of evaluations" if paper_rule else "the test's log-likelihood ratio"
        rule_axes.plot(steps, [p.statistic for p in trace], "x-", color="C2", label=statistic)
        rule_axes.step(steps, [p.target for p in trace], where="post", color="C3", linestyle="--", label=rule_label(rule))
        if (
            paper_rule
            and rule.get("threshold") is None
            and (_guide_return(state) is not None or (trace and not math.isnan(trace[0].target)))
        ):
            rule_axes.plot([], [], " ", label="(the first best is the guide's return)")
        if not paper_rule:
            rule_axes.set(ylabel="evidence")
    axes[-1].set(xlabel="num_timesteps (a hidden roll-in's guide steps not included)")
    for panel in axes:
        panel.legend(loc="best", fontsize="small")
    labels = [text.get_text() for panel in axes for text in panel.get_legend().get_texts()]
    figure.tight_layout()
    directory, name = os.path.split(os.path.abspath(path))
    handle, temporary = tempfile.mkstemp(dir=directory, suffix=os.path.splitext(name)[1] or ".png")
    os.close(handle)
    try:
        figure.savefig(temporary)
        os.replace(temporary, path)
    finally:
        plt.close(figure)
        if os.path.exists(temporary):
            os.remove(temporary)
    return labels


SUBCOMMANDS: list[Callable[[Any], None]] = [
    _add_collect,
    _add_bc,
    _add_pointmaze,
    _add_inspect,
    add_iql_subcommand,
    add_sweep_subcommand,
]


def build_parser() -> argparse.ArgumentParser:
    """:return: the ``sb3-jsrl`` argument parser, one subparser per entry of ``SUBCOMMANDS``"""
    from sb3_jsrl.common.version import __version__

    parser = argparse.ArgumentParser(prog="sb3-jsrl", description="Jump-Start RL for Stable-Baselines3: data and guides")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
    subparsers = parser.add_subparsers(dest="command", required=True)
    for add_subcommand in SUBCOMMANDS:
        add_subcommand(subparsers)
    for subparser in subparsers.choices.values():
        # Also after the subcommand; SUPPRESS keeps the subparser's default from undoing `sb3-jsrl --debug cmd`.
        subparser.add_argument(
            "--debug", action="store_true", default=argparse.SUPPRESS, help="show the traceback of an error"
        )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """
    Entry point of the ``sb3-jsrl`` console script.

    :param argv: arguments (default: ``sys.argv[1:]``)
    :return: exit status, 0 on success and 2 for bad input: an unknown env id or module, a policy that does not fit
        the env, a bad file, a missing extra (one ``error:`` line on stderr; ``--debug`` raises instead, so the
        traceback shows)
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        args.run(args)
    except _EXPECTED_ERRORS as error:
        if args.debug:
            raise
        # One line, whatever the message: the error is the user's to fix, and a traceback would bury it.
        message = " ".join(str(error).split()) or type(error).__name__
        print(f"sb3-jsrl {args.command}: error: {message} (--debug shows the traceback)", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
