"""The ``sb3-jsrl`` command: ``collect`` (roll a policy into a Minari dataset), ``bc`` (train a BC guide from one),
``pointmaze`` (generate PointMaze data), ``inspect`` (a saved run's curriculum), ``iql`` and ``sweep``. Each subcommand
is one ``add`` function in ``SUBCOMMANDS``, so others can be added."""

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym

from sb3_jsrl.common.evaluation import evaluation_line
from sb3_jsrl.common.jsrl_state import check_jsrl_state, passed_stages, saved_schedule
from sb3_jsrl.iql.cli import add_iql_subcommand
from sb3_jsrl.sweep.cli import add_sweep_subcommand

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
        "--policy", required=True, help="random | expert | path/to/guide.pt | ALGO:path/model.zip (e.g. sac:model.zip)"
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
    try:
        state = check_jsrl_state(state)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from error
    return state, timesteps if isinstance(timesteps, int) else None


def _run_inspect(args: argparse.Namespace) -> None:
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
        plot_curriculum(curriculum, args.plot, title=args.model)
        print(f"wrote {args.plot}")


def plot_curriculum(curriculum: dict[str, Any], path: str, title: str) -> None:
    """
    :param curriculum: a run's ``jsrl_state["curriculum"]``
    :param path: the PNG to write (written whole or not at all)
    :param title: the figure's title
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

    evaluations = curriculum.get("evaluations", [])
    steps = [evaluation["timestep"] for evaluation in evaluations]
    figure, horizon_axes = plt.subplots(figsize=(6, 3.5), dpi=100)
    horizons = [e.get("horizon", curriculum["horizons"][e["stage"]]) for e in evaluations]
    horizon_axes.step(steps, horizons, where="post", color="C0")
    horizon_axes.set(
        xlabel="num_timesteps (a hidden roll-in's guide steps not included)", ylabel="guide horizon h", title=title
    )
    return_axes = horizon_axes.twinx()
    return_axes.plot(steps, [e["mean_return"] for e in evaluations], "o", color="C1", fillstyle="none")
    return_axes.set_ylabel("evaluation mean return", color="C1")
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
