"""The ``sb3-jsrl`` command: ``collect`` (roll a policy into a Minari dataset), ``bc`` (train a BC guide from one),
``pointmaze`` (generate PointMaze data), ``inspect`` (a saved run's curriculum), ``iql`` and ``sweep``. Each subcommand
is one ``add`` function in ``SUBCOMMANDS``, so others can be added."""

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import gymnasium as gym

from sb3_jsrl.iql.cli import add_iql_subcommand
from sb3_jsrl.sweep.cli import add_sweep_subcommand

if TYPE_CHECKING:
    from sb3_jsrl.common.curriculum import Curriculum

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
    :return: the ``jsrl_state`` and the model's ``num_timesteps`` (``None`` if absent)
    :raise ValueError: when the file is no SB3 model or holds no JSRL state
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
    return state, timesteps if isinstance(timesteps, int) else None


def _run_inspect(args: argparse.Namespace) -> None:
    import numpy as np

    from sb3_jsrl.common.curriculum import Curriculum

    state, timesteps = read_jsrl_state(args.model)
    curriculum = Curriculum.from_dict(state["curriculum"])
    at = "" if timesteps is None else f", saved at {timesteps} steps"
    print(f"{args.model}: JSRL strategy {state.get('strategy')}{at}")
    best = "none yet" if np.isinf(curriculum.best_moving_average) else f"{curriculum.best_moving_average:.4g}"
    print(
        f"stage horizons {curriculum.horizons}; now stage {curriculum.stage} (h = {curriculum.horizon}); "
        f"best moving average {best}; a stage passes with a moving average of {curriculum.window} evaluations"
    )
    passed = curriculum.passed_stages()
    listed = ", ".join(f"stage {stage} (h = {curriculum.horizons[stage]}) at {step}" for stage, step in passed)
    print(f"passed: {listed or 'none'}")
    print(f"{len(curriculum.evaluations)} evaluations (steps, stage, h, mean return):")
    for evaluation in curriculum.evaluations:
        print(
            f"  {evaluation.timestep:>8} {evaluation.stage:>3} {curriculum.horizons[evaluation.stage]:>5} "
            f"{evaluation.mean_return:.4g}"
        )
    if args.plot:
        measurement = state.get("guide_measurement")
        guide_return = measurement.get("mean_return") if isinstance(measurement, dict) else None
        plot_curriculum(state["curriculum"], args.plot, title=args.model, guide_return=guide_return)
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


def curriculum_trace(curriculum: dict[str, Any], guide_return: float | None = None) -> list[TracePoint]:
    """
    :param curriculum: a saved ``jsrl_state["curriculum"]``; evaluations that carry their ``statistic``, ``target``
        and ``passed`` are drawn as saved, older ones (0.1) are judged again by the paper's rule with the saved
        ``window``, ``tolerance`` and ``threshold``
    :param guide_return: the guide's measured return, where the best started (0.1 saved none: then it is inferred,
        as the saved best when that exceeds every moving average the evaluations give, else no start)
    :return: one point per evaluation
    """
    from sb3_jsrl.common.curriculum import Curriculum, Judgement

    horizons = list(curriculum["horizons"])
    evaluations = list(curriculum.get("evaluations", []))
    stages_after = [e["stage"] for e in evaluations[1:]] + [int(curriculum["stage"])]
    if evaluations and all(key in evaluations[0] for key in ("statistic", "target", "passed")):
        return [
            TracePoint(e["timestep"], e["stage"], horizons[after], e["mean_return"], e["statistic"], e["target"], e["passed"])
            for e, after in zip(evaluations, stages_after, strict=True)
        ]

    def judge_again(best: float | None) -> tuple[list[Judgement], float]:
        # At each evaluation's saved stage: the stages are the run's, the replay gives only what the rule compared.
        replay = Curriculum.from_dict({**curriculum, "stage": 0, "evaluations": [], "best_moving_average": best})
        judged = []
        for evaluation in evaluations:
            replay.stage = evaluation["stage"]
            judged.append(replay.judge(evaluation["timestep"], evaluation["mean_return"], advance=False))
        return judged, replay.best_moving_average

    judged, replayed_best = judge_again(guide_return)
    saved_best = curriculum.get("best_moving_average")
    if guide_return is None and saved_best is not None and saved_best > replayed_best:
        judged, _ = judge_again(saved_best)
    return [
        TracePoint(
            e["timestep"], e["stage"], horizons[after], e["mean_return"], j.moving_average, j.target, after > e["stage"]
        )
        for e, after, j in zip(evaluations, stages_after, judged, strict=True)
    ]


def rule_label(curriculum: dict[str, Any]) -> str:
    """:return: what the stage rule's line is, naming its test or its tolerance"""
    rule = curriculum.get("rule")
    if isinstance(rule, dict) and rule.get("name"):
        return f"target of the stage rule ({rule['name']})"
    if curriculum.get("threshold") is not None:
        return f"target: the threshold {curriculum['threshold']:.4g}"
    return f"target: best moving average - {curriculum['tolerance']:.0%} of |best|"


def plot_curriculum(
    curriculum: "Curriculum | dict[str, Any]", path: str, title: str, guide_return: float | None = None
) -> list[str]:
    """
    Draw the guide horizon over the evaluations (dropping at the evaluation that passed a stage) above the
    evaluations' mean returns, the stage rule's statistic and its target.

    :param curriculum: a :class:`~sb3_jsrl.common.curriculum.Curriculum` or a saved ``jsrl_state["curriculum"]``
    :param path: the PNG to write (written whole or not at all)
    :param title: the figure's title
    :param guide_return: the guide's measured return, the first best (see :func:`curriculum_trace`)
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

    data = curriculum if isinstance(curriculum, dict) else curriculum.to_dict()
    trace = curriculum_trace(data, guide_return)
    steps = [point.timestep for point in trace]
    figure, (horizon_axes, return_axes) = plt.subplots(2, 1, sharex=True, figsize=(7, 5), dpi=100)
    horizon_axes.step(steps, [point.horizon_after for point in trace], where="post", color="C0", label="guide horizon h")
    passes = [point for point in trace if point.passed]
    horizon_axes.plot(
        [p.timestep for p in passes], [p.horizon_after for p in passes], "v", color="C0", label="a stage passed here"
    )
    horizon_axes.yaxis.set_major_locator(MaxNLocator(integer=True))
    horizon_axes.set(ylabel="guide horizon h (steps)", title=title)
    horizon_axes.legend(loc="upper right", fontsize="small")
    return_axes.plot(steps, [p.mean_return for p in trace], "o", color="C1", fillstyle="none", label="evaluation mean return")
    statistic = "moving average of the stage's evaluations" if "window" in data else "the stage rule's statistic"
    return_axes.plot(steps, [p.statistic for p in trace], "x-", color="C2", label=statistic)
    return_axes.step(steps, [p.target for p in trace], where="post", color="C3", linestyle="--", label=rule_label(data))
    best_from_guide = guide_return is not None or (trace and data.get("threshold") is None and not math.isnan(trace[0].target))
    if best_from_guide:
        return_axes.plot([], [], " ", label="(the first best is the guide's return)")
    return_axes.set(xlabel="num_timesteps (a hidden roll-in's guide steps not included)", ylabel="return")
    return_axes.legend(loc="best", fontsize="small")
    labels = [text.get_text() for axes in (horizon_axes, return_axes) for text in axes.get_legend().get_texts()]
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
