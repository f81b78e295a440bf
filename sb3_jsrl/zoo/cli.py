"""``jsrl-zoo``: the RL Baselines3 Zoo's command line with the JSRL algorithms registered."""

import argparse
import importlib.util
import sys
from pathlib import Path
from typing import NoReturn

from sb3_jsrl.common.extensions import install_hint
from sb3_jsrl.zoo.algorithms import JSRL_ALGOS, PACKAGE_ALGOS, config_envs, default_config, register_zoo_algorithms

ZOO_EXTRA = install_hint("zoo")


def with_default_config(argv: list[str]) -> list[str]:
    """
    The zoo reads ``<rl_zoo3 package>/hyperparams/{algo}.yml`` when no ``-conf`` is given, where no JSRL (or
    IQL) file lives: for such an algorithm without ``-conf``, point it at the packaged yml instead.

    :param argv: the arguments of ``rl_zoo3 train`` (without the program and script names)
    :return: ``argv``, with ``--conf-file <packaged yml>`` appended when needed
    """
    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("--algo", default=None)
    parser.add_argument("-conf", "--conf-file", default=None)
    known, _ = parser.parse_known_args(argv)
    if (known.algo in JSRL_ALGOS or known.algo in PACKAGE_ALGOS) and known.conf_file is None:
        return [*argv, "--conf-file", str(default_config(known.algo))]
    return argv


def missing_entry(argv: list[str]) -> str | None:
    """
    rl_zoo3 answers an env without an entry in the yml with a bare ``Hyperparameters not found``, and a yml with a
    Python tag with PyYAML's ``ConstructorError``: say instead which envs have entries and how to add one, or what
    in the file cannot be read.

    :param argv: the arguments of ``rl_zoo3 train``, after :func:`with_default_config`
    :return: the message when the yml cannot be read or ``--env`` has no entry in the config of a JSRL ``--algo``,
        else ``None``
    """
    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("--algo", default=None)
    parser.add_argument("--env", default=None)
    parser.add_argument("-conf", "--conf-file", default=None)
    known, _ = parser.parse_known_args(argv)
    # rl_zoo3 reads python-module configs (``-conf module.path``) by import: only yml files are looked into.
    if known.conf_file is None or not known.conf_file.endswith(("yml", "yaml")):
        return None
    config = Path(known.conf_file)
    if not config.is_file():
        return f"jsrl-zoo train: error: no config file {config}"
    try:
        envs = config_envs(config)
    except ValueError as error:
        return f"jsrl-zoo train: error: {error}"
    if known.algo not in JSRL_ALGOS or known.env is None:
        return None
    if known.env in envs:
        return None
    return (
        f"jsrl-zoo train: error: {config} has no entry for {known.env}; it has {', '.join(envs) or 'none'}.\n"
        f"To train on {known.env}, copy an entry to my.yml under the key {known.env} (the guide spec and the "
        f"algorithm's hyperparameters, see docs/zoo.md) and pass -conf my.yml."
    )


def entries_by_algorithm() -> str:
    """:return: one line per JSRL algorithm: the envs its packaged yml has entries for"""
    try:
        return "\n".join(f"  {algo}: {', '.join(config_envs(default_config(algo)))}" for algo in JSRL_ALGOS)
    except ImportError:  # pyyaml comes with the zoo extra
        return f"  {', '.join(JSRL_ALGOS)} (the envs are listed once the zoo extra is installed: {ZOO_EXTRA})"


def fail(message: str) -> NoReturn:
    """Print ``message`` to stderr and exit with status 2, as argparse does for bad input."""
    print(message, file=sys.stderr)
    sys.exit(2)


def main(argv: list[str] | None = None) -> None:
    """
    ``jsrl-zoo <script> [rl_zoo3 flags] [--trusted]``, where ``<script>`` is one of rl_zoo3's (``train``, ``enjoy``,
    ``plot_train``, ``plot_from_file``, ``all_plots``), with every rl_zoo3 flag. This module lives in sb3_jsrl, whose
    import registers the package's environments, so ``--env sb3_jsrl/CombinationLock-v0`` needs no ``--gym-packages``.
    Without ``--trusted``, ``train`` and ``enjoy`` run no code from the files they read
    (:func:`~sb3_jsrl.zoo.safe_routes.untrusted_zoo`); ``--trusted`` gives rl_zoo3's own behaviour.

    :param argv: the arguments after the program name (default: ``sys.argv[1:]``)
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    if len(argv) == 0 or argv[0] in ("-h", "--help"):
        asked = len(argv) > 0
        print(
            "usage: jsrl-zoo {train,enjoy,plot_train,plot_from_file,all_plots} [rl_zoo3 flags] [--trusted]\n"
            f"JSRL algorithms and the envs of their packaged hyperparams ({default_config('sac_jsrl').parent}):\n"
            f"{entries_by_algorithm()}\n"
            "Another env: copy an entry to my.yml under the env's id and pass -conf my.yml (see docs/zoo.md).\n"
            "--trusted: read hyperparameter strings, run folders and model files as rl_zoo3 does (eval, unpickling), "
            "which runs code from them (see docs/security.md)",
            file=sys.stdout if asked else sys.stderr,
        )
        sys.exit(0 if asked else 2)
    # Imported here, not at the top: rl_zoo3 (the ``zoo`` extra) imports optuna, plotting and the hub client.
    try:
        from rl_zoo3.cli import main as zoo_main
    except ImportError as error:
        fail(f"jsrl-zoo: error: needs the RL Zoo, the zoo extra ({error}): {ZOO_EXTRA}")

    register_zoo_algorithms()
    script, flags = argv[0], [flag for flag in argv[1:] if flag != "--trusted"]
    trusted = "--trusted" in argv[1:]
    if script == "train":
        flags = with_default_config(flags)
        message = missing_entry(flags)
        if message is not None:
            fail(message)
    if script == "enjoy" and "--no-render" not in flags and importlib.util.find_spec("pygame") is None:
        fail(f"jsrl-zoo enjoy: error: rendering needs pygame (in the zoo extra: {ZOO_EXTRA}), or pass --no-render")
    if script == "plot_from_file" and not trusted and not {"-h", "--help"} & set(flags):
        fail(
            "jsrl-zoo plot_from_file: error: rl_zoo3's plot_from_file unpickles its -i file, which runs code from it: "
            "pass --trusted for a file you made yourself (all_plots -o)"
        )
    # rl_zoo3's scripts parse sys.argv themselves; its cli expects the script name at sys.argv[1].
    sys.argv = [sys.argv[0], script, *flags]
    if trusted:
        zoo_main()
        return
    from sb3_jsrl.zoo.safe_routes import untrusted_zoo

    with untrusted_zoo():
        try:
            zoo_main()
        except ValueError as error:
            if "--trusted" not in str(error):
                raise
            fail(f"jsrl-zoo {script}: error: {error}")
