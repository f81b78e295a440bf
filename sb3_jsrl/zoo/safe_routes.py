"""
``jsrl-zoo train`` and ``enjoy`` without running code from the files they read (unless ``--trusted``): rl_zoo3
``eval``s the Python-valued strings of a hyperparameter file, reads a run's ``config.yml`` and ``args.yml`` with
PyYAML's unsafe loader, and unpickles model zips and ``vecnormalize.pkl``. :class:`SafeExperimentManager` overrides
the ``ExperimentManager`` steps that do so in ``train``; ``enjoy`` is one function with no extension point, so
:func:`untrusted_zoo` gives it, for the run, safe versions of the four names it calls them through. What is still
rl_zoo3's own is listed in docs/security.md.
"""

import contextlib
import os
from collections.abc import Iterator
from types import SimpleNamespace
from typing import IO, Any

from rl_zoo3 import enjoy, train, utils
from rl_zoo3.exp_manager import ExperimentManager
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecEnv, VecFrameStack

from sb3_jsrl.common.guide_specs import specs_may_not_opt_in
from sb3_jsrl.common.model_loading import load_model, read_plain_fields
from sb3_jsrl.zoo.literals import evaluate_zoo_string
from sb3_jsrl.zoo.safe_files import check_named_classes, load_vec_normalize, read_zoo_yaml, saved_hyperparams

__all__ = ["SafeExperimentManager", "untrusted_zoo"]

#: The hyperparameters rl_zoo3 ``eval``s when they are strings.
EVALUATED_KEYS = ("policy_kwargs", "replay_buffer_class", "replay_buffer_kwargs", "monitor_kwargs", "normalize")
#: Saved fields a continued run keeps (SB3's ``load`` restores them; the safe loader's acting defaults would not).
_TRAINING_FIELDS = ("buffer_size", "optimize_memory_usage", "replay_buffer_kwargs")


class SafeExperimentManager(ExperimentManager):
    """rl_zoo3's ``ExperimentManager`` that accepts only the classes :func:`~sb3_jsrl.zoo.safe_files.check_named_classes`
    accepts, evaluates hyperparameter strings with the restricted evaluator, continues a run (``-i``) from a model
    loaded by the package's safe loader, and reads a ``vecnormalize.pkl`` safely."""

    def _preprocess_hyperparams(self, hyperparams: dict[str, Any]) -> Any:
        check_named_classes(hyperparams, self.config)
        for key in EVALUATED_KEYS:
            if isinstance(hyperparams.get(key), str):
                hyperparams[key] = evaluate_zoo_string(hyperparams[key], f"{self.config}: {key}")
        return super()._preprocess_hyperparams(hyperparams)

    def _load_pretrained_agent(self, hyperparams: dict[str, Any], env: VecEnv) -> BaseAlgorithm:
        replay_buffer = os.path.join(os.path.dirname(self.trained_agent), "replay_buffer.pkl")
        if os.path.exists(replay_buffer):
            raise ValueError(
                f"{replay_buffer} lies beside the model: a replay buffer is stored pickled, so loading it runs code from "
                "the file. Pass --trusted to load it as rl_zoo3 does (only if you trust it), or move it away to continue "
                "without it"
            )
        print("Loading pretrained agent")
        # As rl_zoo3: the policy and its kwargs are the saved ones.
        kwargs = {key: value for key, value in hyperparams.items() if key not in ("policy", "policy_kwargs")}
        saved = read_plain_fields(self.trained_agent)
        kwargs = {**{key: saved[key] for key in _TRAINING_FIELDS if key in saved}, **kwargs}
        return load_model(
            utils.ALGOS[self.algo],
            self.trained_agent,
            env=env,
            device=self.device,
            seed=self.seed,
            tensorboard_log=self.tensorboard_log,
            verbose=self.verbose,
            **kwargs,
        )

    def _maybe_normalize(self, env: VecEnv, eval_env: bool) -> VecEnv:
        path = os.path.join(os.path.dirname(self.trained_agent), self.env_name, "vecnormalize.pkl")
        if not os.path.exists(path):
            return super()._maybe_normalize(env, eval_env)
        print("Loading saved VecNormalize stats")
        normalized = load_vec_normalize(path, env)
        if eval_env:
            normalized.training = False
            normalized.norm_reward = False
        return normalized


class _SafeLoading:
    """Stands for an algorithm in ``enjoy``'s ``ALGOS[algo].load(...)``: the package's safe loader, in the env
    ``enjoy`` made (SB3 stores the spaces only pickled)."""

    def __init__(self, algorithm: type[BaseAlgorithm], made: SimpleNamespace) -> None:
        self.algorithm = algorithm
        self.made = made

    def load(self, path: str, custom_objects: Any = None, device: str = "auto", **kwargs: Any) -> BaseAlgorithm:
        # custom_objects replace pickled fields, which the safe loader never reads.
        kwargs.pop("env", None)
        return load_model(self.algorithm, path, env=self.made.env, device=device, **kwargs)


def _safe_test_env(made: SimpleNamespace) -> Any:
    original: Any = utils.create_test_env

    def create_test_env(env_id: str, stats_path: str | None = None, hyperparams: Any = None, **kwargs: Any) -> VecEnv:
        # rl_zoo3 unpickles vecnormalize.pkl when given stats_path: the env is made without it, then normalized and
        # frame-stacked here as rl_zoo3 does.
        env = original(env_id, stats_path=None, hyperparams=hyperparams, **kwargs)
        if stats_path is not None:
            if hyperparams["normalize"]:
                print("Loading running average")
                print(f"with params: {hyperparams['normalize_kwargs']}")
                path = os.path.join(stats_path, "vecnormalize.pkl")
                if not os.path.exists(path):
                    raise ValueError(f"VecNormalize stats {path} not found")
                env = load_vec_normalize(path, env)
                env.training = False
                env.norm_reward = False
            n_stack = hyperparams.get("frame_stack", 0)
            if n_stack > 0:
                print(f"Stacking {n_stack} frames")
                env = VecFrameStack(env, n_stack)
        made.env = env
        return env

    return create_test_env


def _safe_yaml_load(stream: IO[str], Loader: Any = None) -> Any:  # the keyword of yaml.load
    return read_zoo_yaml(stream, getattr(stream, "name", "the YAML file"))


@contextlib.contextmanager
def _swapped(module: Any, name: str, value: Any) -> Iterator[None]:
    original = getattr(module, name)
    setattr(module, name, value)
    try:
        yield
    finally:
        setattr(module, name, original)


@contextlib.contextmanager
def untrusted_zoo() -> Iterator[None]:
    """
    Within this context, a guide spec cannot opt in to trust itself
    (:func:`~sb3_jsrl.common.guide_specs.specs_may_not_opt_in`), rl_zoo3's ``train`` uses
    :class:`SafeExperimentManager`, and ``enjoy`` reads the run's
    YAML with :func:`~sb3_jsrl.zoo.safe_files.read_zoo_yaml`, its ``normalize`` with the restricted evaluator, its
    ``vecnormalize.pkl`` with :func:`~sb3_jsrl.zoo.safe_files.load_vec_normalize`, and its model with
    :func:`~sb3_jsrl.common.model_loading.load_model`. Call it after the algorithms are registered.
    """
    made = SimpleNamespace(env=None)
    algorithms = {name: _SafeLoading(algorithm, made) for name, algorithm in utils.ALGOS.items()}
    with contextlib.ExitStack() as stack:
        stack.enter_context(specs_may_not_opt_in())
        stack.enter_context(_swapped(train, "ExperimentManager", SafeExperimentManager))
        stack.enter_context(_swapped(enjoy, "get_saved_hyperparams", saved_hyperparams))
        stack.enter_context(_swapped(enjoy, "yaml", SimpleNamespace(load=_safe_yaml_load, UnsafeLoader=None)))
        stack.enter_context(_swapped(enjoy, "create_test_env", _safe_test_env(made)))
        stack.enter_context(_swapped(enjoy, "ALGOS", algorithms))
        yield
