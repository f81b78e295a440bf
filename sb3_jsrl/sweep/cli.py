"""``sb3-jsrl sweep run | trial | report``: the subcommand, added to ``sb3-jsrl`` by :func:`add_sweep_subcommand`."""

import argparse
import shlex
import sys
from typing import Any


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive whole number, got {text}")
    return value


def _non_negative(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text}")
    return value


def add_sweep_subcommand(subparsers: Any) -> None:
    """:param subparsers: the ``sb3-jsrl`` subparsers, to which ``sweep`` (with ``run``, ``trial``, ``report``) is added"""
    sweep = subparsers.add_parser("sweep", help="run a grid of tasks x methods x seeds on Ray and report it with rliable")
    commands = sweep.add_subparsers(dest="sweep_command", required=True)

    run = commands.add_parser("run", help="run every unfinished trial of a spec (finished ones are skipped)")
    run.add_argument("spec", help="the sweep spec (YAML, see docs/sweep.md)")
    run.add_argument(
        "--storage", required=True, help="results folder or object-store URI (s3://bucket/prefix); on a cluster, shared"
    )
    run.add_argument("--address", default=None, help="a running Ray cluster: auto or HOST:PORT (default: embedded Ray)")
    run.add_argument("--max-concurrent", type=_positive, default=None, help="at most this many trials at once")
    run.add_argument("--max-failures", type=_non_negative, default=1, help="retries of a failing trial (default 1)")
    run.add_argument("--quiet", action="store_true", help="no progress line")
    run.add_argument(
        "--rerun-changed",
        action="store_true",
        help="run again the finished trials whose recorded settings differ from the spec's (without it, such trials "
        "make the run refuse to start)",
    )
    run.set_defaults(run=_run)

    trial = commands.add_parser("trial", help="run one trial alone, in this process (the same files as in a sweep)")
    trial.add_argument("spec", help="the sweep spec")
    trial.add_argument("--task", required=True)
    trial.add_argument("--method", required=True)
    trial.add_argument("--seed", type=int, required=True)
    trial.add_argument("--storage", required=True, help="results folder or object-store URI")
    trial.add_argument(
        "--rerun-changed", action="store_true", help="run it again if it finished with settings other than the spec's"
    )
    trial.set_defaults(run=_trial)

    report = commands.add_parser("report", help="IQM, bootstrap CIs, profiles and curves of a sweep's results")
    report.add_argument("storage", help="the sweep's results folder or object-store URI")
    report.add_argument("--reps", type=_positive, default=2000, help="bootstrap resamples (default 2000)")
    report.add_argument(
        "--earlier",
        action="append",
        default=[],
        metavar="SCORES_CSV",
        help="scores.csv of an earlier report of this sweep (a storage that is gone or elsewhere): its trials that the "
        "storage does not hold are reported too; repeatable",
    )
    report.add_argument(
        "--strict",
        action="store_true",
        help="fail (and write nothing) if any result file is refused, instead of reporting without it",
    )
    report.set_defaults(run=_report)


def _run(args: argparse.Namespace) -> None:
    from sb3_jsrl.sweep.runner import run_sweep
    from sb3_jsrl.sweep.spec import load_spec

    summary = run_sweep(
        load_spec(args.spec),
        args.storage,
        address=args.address,
        max_concurrent=args.max_concurrent,
        max_failures=args.max_failures,
        quiet=args.quiet,
        rerun_changed=args.rerun_changed,
    )
    if summary.interrupted:
        print(f"interrupted: the trials in flight are lost; run the same command to continue ({shlex.quote(args.storage)})")
        raise SystemExit(130)
    rerun = f" ({summary.rerun} of them again, with the spec's settings)" if summary.rerun else ""
    elsewhere = f", {summary.finished_elsewhere} by another sweep meanwhile" if summary.finished_elsewhere else ""
    changed = f", {len(summary.changed_cells)} by another sweep with other settings" if summary.changed_cells else ""
    print(
        f"{summary.finished} trials finished now{rerun}, {summary.skipped} before{elsewhere}{changed}, {summary.failed} "
        f"failed, {summary.held} left to another sweep; report: sb3-jsrl sweep report {shlex.quote(args.storage)}"
    )
    if summary.failed or summary.changed_cells:
        raise SystemExit(1)


def _trial(args: argparse.Namespace) -> None:
    import uuid

    from sb3_jsrl.sweep.runner import changed_message, changed_trials, record_spec
    from sb3_jsrl.sweep.spec import load_spec
    from sb3_jsrl.sweep.storage import open_storage, trial_dir
    from sb3_jsrl.sweep.trial import execute_trial, trial_command

    spec = load_spec(args.spec)
    cell = (args.task, args.method, args.seed)
    config = spec.trial_config(*cell)
    storage = open_storage(args.storage)
    command = trial_command(args.spec, args.task, args.method, args.seed, args.storage)
    _, changed = changed_trials(spec, storage, [cell])
    if changed and not args.rerun_changed:
        raise ValueError(changed_message(storage, changed, command))
    record_spec(spec, storage)  # so that a report can be made of cells run one by one
    outcome = execute_trial(config, storage.portable, command, owner=uuid.uuid4().hex, rerun_changed=args.rerun_changed)
    directory = trial_dir(storage, args.task, args.method, args.seed)
    if outcome["status"] == "changed":  # another process finished it meanwhile, with other settings
        raise ValueError(changed_message(storage, {cell: outcome["changes"]}, command))
    messages = {
        "finished": f"wrote {directory}/result.json",
        "skipped": f"{directory} is finished already (delete its result.json to run it again)",
        "held": f"another process is running this trial ({directory}/claim.json)",
        "failed": f"failed: {outcome.get('error')}; traceback in {directory}/error.txt",
    }
    print(messages[outcome["status"]], file=sys.stdout if outcome["status"] != "failed" else sys.stderr)
    if outcome["status"] in ("failed", "held"):
        raise SystemExit(1)


def _report(args: argparse.Namespace) -> None:
    from sb3_jsrl.sweep.report import write_report

    print(write_report(args.storage, reps=args.reps, earlier=args.earlier, strict=args.strict))
