"""The hidden roll-in: the guide's first steps of an episode run inside the sub-envs, out of the learner's sight.

For an on-policy learner the guide's steps are part of the start-state distribution: the learner's first observation
of an episode is the state the guide reached after ``h`` steps. The steps run through ``VecEnv.env_method`` on one
sub-env at a time (docs/on_policy.md explains why not a wrapper inside each sub-env), so a ``Monitor`` inside the
sub-env records whole episodes, guide steps included.
"""

from collections.abc import Callable
from copy import deepcopy
from typing import Any, Literal

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs

from sb3_jsrl.common.guides import GuideAdapter

RollIn = Literal["visible", "hidden"]
ROLL_INS = ("visible", "hidden")

# An episode that ends during its roll-in is started again; this many in a row means the horizon outlasts the episodes.
MAX_ENDED_ROLL_INS = 100


def check_roll_in(roll_in: Any) -> RollIn:
    """
    :param roll_in: a roll-in mode given by the user
    :return: the same mode
    """
    if roll_in not in ROLL_INS:
        raise ValueError(f"roll_in must be one of {ROLL_INS}, got {roll_in!r}")
    return roll_in  # type: ignore[no-any-return]


def set_row(batch: VecEnvObs, index: int, observation: Any) -> None:
    """
    Write one sub-env's raw observation into a batch of observations, as the VecEnv would have stacked it.

    :param batch: the batched observations (an array, or a dict of arrays for Dict spaces), changed in place
    :param index: the sub-env's index
    :param observation: that sub-env's observation as its gymnasium env returned it
    """
    if isinstance(batch, dict):
        for key, values in batch.items():
            values[index] = observation[key]
    else:
        batch[index] = observation  # type: ignore[index]


class HiddenRollIn:
    """
    Rolls the guide in at the start of episodes of chosen sub-envs of a base VecEnv: sub-env ``i`` takes ``h_i``
    guide steps through ``env_method("step", ...)``, one sub-env at a time, with one batched guide call per step for
    all sub-envs that roll in at once. An episode that ends during its roll-in is reset (``env_method("reset")``,
    as the VecEnv's own auto-reset does it) and rolled in again with a newly drawn horizon.

    If the sub-envs have ``action_masks`` (as MaskablePPO's envs do), every guide action is checked against the mask
    of its state before it is executed.

    :param venv: the base VecEnv (not a wrapper: ``env_method`` returns the sub-envs' raw observations, which must be
        what ``venv`` itself returns)
    :param guide: the guide, acting on batches of ``venv``'s observations
    """

    def __init__(self, venv: VecEnv, guide: GuideAdapter) -> None:
        if isinstance(venv, VecEnvWrapper):
            raise ValueError(
                f"The hidden roll-in steps the sub-envs themselves, so it must wrap the base VecEnv (DummyVecEnv, "
                f"SubprocVecEnv), got {type(venv).__name__}: put JSRLVecEnvWrapper(..., roll_in='hidden') directly around "
                f"the base VecEnv and other VecEnv wrappers above it"
            )
        self.venv = venv
        self.guide = guide
        self.check_masks = venv.has_attr("action_masks")

    def run(
        self,
        observations: VecEnvObs,
        env_indices: np.ndarray,
        horizons: np.ndarray,
        draw_horizons: Callable[[int], np.ndarray],
    ) -> tuple[VecEnvObs, np.ndarray, list[list[dict[str, Any]]], int]:
        """
        :param observations: the batch of current observations, in which the listed sub-envs have just reset
        :param env_indices: the sub-envs whose episodes start now
        :param horizons: their horizons, one per index
        :param draw_horizons: ``n -> n`` horizons for episodes that restart after ending during their roll-in
        :return: the observations after the roll-ins (a new batch), the horizon each listed sub-env's episode got, and
            per listed sub-env the infos of the final steps of episodes that ended during the roll-in (with the
            ``Monitor``'s ``"episode"`` entry), and the guide's steps
        """
        horizons = np.array(horizons, dtype=np.int64)
        if not (horizons > 0).any():
            return observations, horizons, [[] for _ in env_indices], 0
        observations = deepcopy(observations)
        remaining = horizons.copy()
        ended: list[list[dict[str, Any]]] = [[] for _ in env_indices]
        ended_in_a_row = np.zeros(len(env_indices), dtype=np.int64)
        steps = 0
        self.guide.reset(env_indices)
        while True:
            rolling = np.flatnonzero(remaining > 0)
            if len(rolling) == 0:
                return observations, horizons, ended, steps
            # The guide acts on the whole batch (a recurrent guide's state for the other sub-envs is never used again:
            # theirs is reset at their next roll-in); only the rows of rolling sub-envs are executed.
            actions = self.guide.act(observations)
            if self.check_masks:
                self._check_masks(actions, env_indices[rolling])
            for k in rolling.tolist():
                i = int(env_indices[k])
                observation, _, terminated, truncated, info = self.venv.env_method("step", actions[i], indices=[i])[0]
                steps += 1
                remaining[k] -= 1
                if terminated or truncated:
                    ended[k].append(info)
                    ended_in_a_row[k] += 1
                    observation, _ = self.venv.env_method("reset", indices=[i])[0]
                    if ended_in_a_row[k] >= MAX_ENDED_ROLL_INS:
                        # Reset first: the env stays usable (a later learn steps it) after this error.
                        raise RuntimeError(
                            f"{MAX_ENDED_ROLL_INS} episodes in a row of sub-env {i} ended during the guide's roll-in "
                            f"(last horizon {horizons[k]}): the guide horizon outlasts the episodes; use shorter horizons"
                        )
                    horizons[k] = remaining[k] = draw_horizons(1)[0]
                    self.guide.reset(np.array([i]))
                set_row(observations, i, observation)

    def _check_masks(self, actions: np.ndarray, env_indices: np.ndarray) -> None:
        masks = self.venv.env_method("action_masks", indices=env_indices.tolist())
        action_space = self.venv.action_space
        for i, mask in zip(env_indices.tolist(), masks, strict=True):
            mask = np.asarray(mask, dtype=bool).reshape(-1)
            if isinstance(action_space, spaces.Discrete):
                allowed = bool(mask[int(actions[i]) - int(action_space.start)])
            elif isinstance(action_space, spaces.MultiDiscrete):
                offsets = np.concatenate([[0], np.cumsum(action_space.nvec.reshape(-1))[:-1]])
                allowed = bool(mask[offsets + np.asarray(actions[i]).reshape(-1) - action_space.start.reshape(-1)].all())
            else:
                raise TypeError(f"Action masks need Discrete or MultiDiscrete actions, got {action_space}")
            if not allowed:
                raise ValueError(
                    f"The guide chose action {actions[i]!r} in sub-env {i}, which the sub-env's action mask forbids "
                    f"(mask {mask.astype(int).tolist()})"
                )
