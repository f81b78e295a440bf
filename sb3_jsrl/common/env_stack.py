"""Placing a JSRLVecEnvWrapper in an existing VecEnv stack, and taking it out again."""

from collections.abc import Callable

from stable_baselines3.common.vec_env import VecCheckNan, VecEnv, VecEnvWrapper, VecMonitor, VecTransposeImage

from sb3_jsrl.common.jsrl_vec_env import JSRLVecEnvWrapper

# Wrappers that change neither what the guide should see nor any statistics, so ours may go beneath them.
TRANSPARENT_WRAPPERS = (VecTransposeImage, VecMonitor, VecCheckNan)


def insert_jsrl_wrapper(
    venv: VecEnv, make_wrapper: Callable[[VecEnv], JSRLVecEnvWrapper], role: str
) -> tuple[VecEnv, JSRLVecEnvWrapper, VecEnvWrapper | None]:
    """
    Put a JSRL wrapper right above the base VecEnv, beneath transparent wrappers (such as the ``VecTransposeImage``
    SB3 adds for image observations), so the guide sees the env's raw observations.

    :param venv: the env stack
    :param make_wrapper: builds the JSRL wrapper around the base VecEnv
    :param role: "training" or "evaluation", for the error message
    :return: the new top of the stack, the JSRL wrapper, and the wrapper directly above it (``None`` if it is the top)
    """
    parent: VecEnvWrapper | None = None
    base = venv
    while isinstance(base, VecEnvWrapper):
        if not isinstance(base, TRANSPARENT_WRAPPERS):
            raise ValueError(
                f"The {role} env is wrapped in {type(base).__name__}, which sb3-jsrl cannot safely wrap on its own "
                f"(the guide must see the same observations in training and evaluation). Wrap both envs explicitly, "
                f"with JSRLVecEnvWrapper directly around the base VecEnv, e.g. "
                f"`VecNormalize(JSRLVecEnvWrapper(make_vec_env(...), guide))` for training and "
                f"`VecNormalize(JSRLVecEnvWrapper(make_vec_env(...), guide), training=False)` for evaluation, then "
                f"use JSRLCallback(eval_env=...) without a guide."
            )
        parent, base = base, base.venv
    wrapper = make_wrapper(base)
    if parent is None:
        return wrapper, wrapper, None
    parent.venv = wrapper
    return venv, wrapper, parent


def base_vec_env(venv: VecEnv) -> VecEnv:
    """
    :param venv: a VecEnv, possibly wrapped
    :return: the VecEnv beneath all its wrappers
    """
    while isinstance(venv, VecEnvWrapper):
        venv = venv.venv
    return venv


def remove_jsrl_wrapper(top: VecEnv, wrapper: JSRLVecEnvWrapper, parent: VecEnvWrapper | None) -> VecEnv:
    """
    Undo :func:`insert_jsrl_wrapper`.

    :param top: the top of the stack
    :param wrapper: the JSRL wrapper that was inserted
    :param parent: the wrapper directly above it, ``None`` if it is the top
    :return: the top of the stack without the JSRL wrapper
    """
    if parent is None:
        return wrapper.venv
    parent.venv = wrapper.venv
    return top
