"""The JSRL algorithm names of the RL Zoo (``--algo sac_jsrl``) and where the zoo learns about them."""

from pathlib import Path

#: JSRL name -> the zoo's name of the algorithm that trains the learner. JSRL itself comes from the yml
#: (``vec_env_wrapper: sb3_jsrl.JSRLVecEnvWrapper``, ``callback: sb3_jsrl.JSRLCallback``), so each JSRL name maps
#: to the plain SB3 / sb3-contrib class: saved models load with that class, with or without sb3-jsrl.
JSRL_ALGOS: dict[str, str] = {
    "sac_jsrl": "sac",
    "td3_jsrl": "td3",
    "ddpg_jsrl": "ddpg",
    "dqn_jsrl": "dqn",
    "qrdqn_jsrl": "qrdqn",
    "tqc_jsrl": "tqc",
    "iql_jsrl": "iql",
    "qtopt_jsrl": "qtopt",
}

#: sb3-jsrl's own algorithms, added to the zoo under their own names (``--algo iql``: the IQL paper's baseline;
#: ``--algo qtopt``: the JSRL paper's grasping learner).
PACKAGE_ALGOS = ("iql", "qtopt")


def register_zoo_algorithms() -> None:
    """
    Add the JSRL algorithms to the RL Zoo's tables: ``ALGOS`` (``train`` and ``enjoy``), and the hyperparameter
    samplers and converters of ``-optimize`` (the learner's search space is its base algorithm's). This is the
    zoo's documented route for outside algorithms; ``jsrl-zoo`` calls it in its ``main()``, never on import.
    """
    from rl_zoo3 import hyperparams_opt, utils

    from sb3_jsrl.iql import IQL
    from sb3_jsrl.qtopt import QTOpt

    utils.ALGOS["iql"] = IQL
    utils.ALGOS["qtopt"] = QTOpt
    for jsrl_name, base_name in JSRL_ALGOS.items():
        utils.ALGOS[jsrl_name] = utils.ALGOS[base_name]
        # The zoo has no search space for IQL or QT-Opt: -optimize is for the algorithms it knows.
        if base_name in hyperparams_opt.HYPERPARAMS_SAMPLER:
            hyperparams_opt.HYPERPARAMS_SAMPLER[jsrl_name] = hyperparams_opt.HYPERPARAMS_SAMPLER[base_name]
            hyperparams_opt.HYPERPARAMS_CONVERTER[jsrl_name] = hyperparams_opt.HYPERPARAMS_CONVERTER[base_name]


def hyperparams_dir() -> Path:
    """
    :return: the folder of the package's ``{algo}_jsrl.yml`` files: inside the installed package (a wheel ships it
        as ``sb3_jsrl/hyperparams``), or the repository's top-level ``hyperparams/`` in a source checkout whose
        ``sb3_jsrl/hyperparams`` symlink was not kept (the layout and fallback of rl_zoo3 itself)
    """
    package_dir = Path(__file__).resolve().parent.parent
    packaged = package_dir / "hyperparams"
    return packaged if packaged.is_dir() else package_dir.parent / "hyperparams"


def default_config(algo: str) -> Path:
    """
    :param algo: a JSRL algorithm name, e.g. ``"sac_jsrl"``, or one of :data:`PACKAGE_ALGOS`
    :return: the packaged yml file with that algorithm's hyperparameters
    """
    if algo not in JSRL_ALGOS and algo not in PACKAGE_ALGOS:
        raise ValueError(f"{algo!r} is not a JSRL algorithm; expected one of {sorted([*JSRL_ALGOS, *PACKAGE_ALGOS])}")
    return hyperparams_dir() / f"{algo}.yml"


def config_envs(config_file: Path) -> list[str]:
    """
    :param config_file: a zoo hyperparameter yml
    :return: the env ids it has entries for, in file order
    :raise ValueError: when the file is not a YAML mapping of env ids, or holds Python tags (rl_zoo3 reads it with
        ``yaml.safe_load``, which refuses them)
    """
    import yaml

    with open(config_file) as file_handler:
        try:
            entries = yaml.safe_load(file_handler)
        except yaml.YAMLError as error:
            raise ValueError(
                f"{config_file} is not a zoo hyperparameter file: {' '.join(str(error).split())} (a hyperparameter file "
                "is plain YAML, read with yaml.safe_load: Python tags such as !!python/... are not read; write Python "
                'values as strings, e.g. policy_kwargs: "dict(net_arch=[64, 64])")'
            ) from None
    if not isinstance(entries, dict):
        raise ValueError(f"{config_file} is not a zoo hyperparameter file (expected a mapping of env ids)")
    return [str(env_id) for env_id in entries]
