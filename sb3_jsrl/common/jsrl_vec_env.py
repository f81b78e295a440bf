"""The guide-aware VecEnv wrapper: per sub-env, the guide acts for the first h steps of each episode."""

from collections.abc import Sequence

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, unwrap_vec_wrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from sb3_jsrl.common.guides import GuideAdapter, GuideLike
from sb3_jsrl.common.roll_in import HiddenRollIn, RollIn, check_roll_in
from sb3_jsrl.common.schedules import FixedHorizon, RandomHorizons, Schedule
from sb3_jsrl.common.step_permit import StepPermit


class JSRLVecEnvWrapper(VecEnvWrapper):
    """
    Jump-start rollouts (Uchendu et al. 2023): in every sub-env, the guide takes the first ``h`` steps of each
    episode (steps ``0 .. h-1``) and the actions given to ``step`` are used afterwards; ``h = 0`` is the learner alone.

    A :class:`~sb3_jsrl.common.schedules.Schedule` decides each new episode's ``h`` (:attr:`schedule`;
    :attr:`horizon` and :attr:`random_horizons` are shorthands for the fixed and the random one). A new schedule, or
    a schedule's new stage (:meth:`schedule_changed`), never changes an episode under way: each sub-env picks up the
    new horizon at its next episode start (or at once, if its episode has not taken a step yet).
    ``infos[i]["guide_acted"]`` and ``infos[i]["executed_action"]`` report, per step, who acted and what was executed,
    which :class:`~sb3_jsrl.JSRLCallback` uses to make the replay buffer hold the executed actions.

    While a callback records the steps (:meth:`record_with`), the guide acts only on steps its
    :class:`~sb3_jsrl.common.step_permit.StepPermit` grants, so that no guide action is ever executed without being
    stored; an episode with an unpermitted step runs on without the guide.

    :param venv: the vectorized environment to wrap (raw observations: the guide sees what this env returns)
    :param guide: an SB3 model or policy, an ``EnvMethodGuide``, a callable ``obs -> actions``, or a guide spec string
    :param horizon: guide horizon for every episode that starts from now on
    :param deterministic_guide: whether SB3 guides act deterministically (no exploration on guide steps)
    :param seed: seed of the generator that schedules draw horizons with
    :param roll_in: ``"visible"``: the guide's steps go through ``step`` like the learner's (the paper's off-policy
        JSRL: they reach the replay buffer); ``"hidden"``: each episode's guide steps run inside the sub-env as soon
        as it starts (:class:`~sb3_jsrl.common.roll_in.HiddenRollIn`), so ``reset`` and ``step`` return the state the
        guide reached and every step the caller sees is the learner's (on-policy JSRL). Episodes that end during a
        hidden roll-in are reported in ``infos[i]["roll_in_episodes"]`` of sub-env ``i``'s next step.
    """

    def __init__(
        self,
        venv: VecEnv,
        guide: GuideLike | str,
        horizon: int = 0,
        deterministic_guide: bool = True,
        seed: int | None = None,
        roll_in: RollIn = "visible",
    ) -> None:
        super().__init__(venv)
        self.guide_adapter = GuideAdapter(guide, venv, deterministic=deterministic_guide)
        self.roll_in = check_roll_in(roll_in)
        self._hidden_roll_in = HiddenRollIn(venv, self.guide_adapter) if roll_in == "hidden" else None
        #: Environment steps the guide has taken through this wrapper, visible and hidden: the one guide-step counter
        #: (JSRLCallback sets it to a resumed run's count when training starts).
        self.guide_steps = 0
        self._roll_in_episodes: list[list[dict]] = [[] for _ in range(self.num_envs)]
        self.rng = np.random.default_rng(seed)
        # Until the first reset, episodes under way are not ours to jump-start.
        self.episode_horizons = np.zeros(self.num_envs, dtype=np.int64)
        # Per-step bookkeeping in Python ints, as numpy calls on arrays this small cost microseconds each
        # (docs/benchmarks.md): a sub-env's episode step is the wrapper's step count minus the step its episode
        # started at, and its guide acts while the step count is below its _guide_until.
        self._step_count = 0
        self._episode_first_steps = np.zeros(self.num_envs, dtype=np.int64)
        self._guide_until = np.zeros(self.num_envs, dtype=np.int64)
        # The guide steps left in the longest-guided episode under way: 0 is the learner alone, with no numpy call.
        self._guide_steps_left = 0
        self._learner_everywhere = _read_only(np.zeros(self.num_envs, dtype=bool))
        self._guide_everywhere = _read_only(np.ones(self.num_envs, dtype=bool))
        self._learner_flags, self._guide_flags = [False] * self.num_envs, [True] * self.num_envs
        self.guide_acting = self._learner_everywhere
        self._last_obs: VecEnvObs | None = None
        self._executed_actions: np.ndarray | None = None
        self._permit: StepPermit | None = None
        #: Set by JSRLCallback when it put this wrapper into a training env, which it takes out again after learn().
        self.inserted_by_callback = False
        self._schedule: Schedule = FixedHorizon(horizon)

    @property
    def guide(self) -> GuideLike:
        """The guide, as given (or as its spec string named it)."""
        return self.guide_adapter.guide

    @property
    def guide_acted(self) -> bool:
        """Whether the guide acted in any sub-env on the last step."""
        return self.guide_acting is not self._learner_everywhere

    @property
    def guide_acted_everywhere(self) -> bool:
        """Whether the guide acted in every sub-env on the last step."""
        return self.guide_acting is self._guide_everywhere

    @property
    def executed_actions(self) -> np.ndarray:
        """The actions every sub-env executed on the last step (the guide's where :attr:`guide_acting`)."""
        assert self._executed_actions is not None
        return self._executed_actions

    @property
    def episode_steps(self) -> np.ndarray:
        """Per sub-env, the steps its episode under way has taken (a hidden roll-in's included)."""
        return self._step_count - self._episode_first_steps

    def _update_guide_window(self) -> None:
        """After a change of :attr:`episode_horizons` or of the episodes' first steps."""
        self._guide_until = self._episode_first_steps + self.episode_horizons
        self._guide_steps_left = max(0, int(self._guide_until.max(initial=0)) - self._step_count)

    @property
    def schedule(self) -> Schedule:
        """What decides the guide horizon of every episode that starts from now on."""
        return self._schedule

    @schedule.setter
    def schedule(self, schedule: Schedule) -> None:
        if not isinstance(schedule, Schedule):
            raise TypeError(f"schedule must be a Schedule (sb3_jsrl.schedules), got {schedule!r}")
        self._schedule = schedule
        self.schedule_changed()

    def schedule_changed(self) -> None:
        """The schedule moved (a new stage): episodes that have not taken a step yet take their horizon again."""
        self._redraw_unstarted_episodes()

    @property
    def horizon(self) -> int:
        """The horizon evaluation uses; setting it gives every episode that starts from now on this horizon."""
        return self._schedule.eval_horizon()

    @horizon.setter
    def horizon(self, horizon: int) -> None:
        self.schedule = FixedHorizon(horizon)

    @property
    def random_horizons(self) -> list[int] | None:
        """When set, each sub-env draws its horizon uniformly from these at every episode start (JSRL-Random)."""
        return self._schedule.horizons if isinstance(self._schedule, RandomHorizons) else None

    @random_horizons.setter
    def random_horizons(self, horizons: Sequence[int] | None) -> None:
        self.schedule = FixedHorizon(0) if horizons is None else RandomHorizons(horizons)

    def record_with(self, permit: StepPermit | None) -> None:
        """
        :param permit: taken before every step (and reset) in which the guide would act; the guide acts only if it
            was granted (a recording callback grants a step when it will store its executed actions). ``None``: the
            guide acts whenever its horizon says so (evaluation, or the wrapper on its own)
        """
        self._permit = permit

    def adopt_episodes(self, observations: VecEnvObs, at_start: np.ndarray) -> None:
        """
        Take over episodes that started before this wrapper was in the env stack: those at their first step are
        jump-started from here, the others run on without the guide until their next episode.

        :param observations: the current observations of the wrapped env (as it returns them)
        :param at_start: per sub-env, whether its episode has not taken a step yet
        """
        self._last_obs = observations
        # Episodes under way started before now (at least a step ago): a new schedule must not jump-start them.
        self._episode_first_steps[:] = self._step_count - 1
        self.episode_horizons[:] = 0
        self._update_guide_window()
        self._start_episodes(np.flatnonzero(at_start))

    def _redraw_unstarted_episodes(self) -> None:
        # An episode that has been reset but has not taken a step yet has not started: it takes the new horizon.
        # After a hidden roll-in the episode has started, whatever its horizon.
        if self._last_obs is not None and self._hidden_roll_in is None:
            unstarted = np.flatnonzero(self.episode_steps == 0)
            self.episode_horizons[unstarted] = self._next_horizons(len(unstarted))
            self._update_guide_window()

    def _next_horizons(self, n: int) -> np.ndarray:
        return self._schedule.episode_horizons(n, self.rng)

    def _start_episodes(self, env_indices: np.ndarray) -> None:
        self._episode_first_steps[env_indices] = self._step_count
        horizons = self._next_horizons(len(env_indices))
        self.episode_horizons[env_indices] = horizons
        self.guide_adapter.reset(env_indices)
        # With no guide step left anywhere, new episodes without one leave the window closed.
        if self._guide_steps_left > 0 or horizons.any():
            self._update_guide_window()

    def reset(self) -> VecEnvObs:
        obs = self.venv.reset()
        self._start_episodes(np.arange(self.num_envs))
        # A reset is no step of learn: only the callback's own restart may roll in (StepPermit explains why).
        permitted = self._permit is None or self._permit.take_reset()
        obs = self._roll_in(obs, np.arange(self.num_envs), permitted)
        self._last_obs = obs
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self.guide_acting = self._learner_everywhere
        if self._guide_steps_left > 0:
            actions = self._guide_where_it_acts(actions)
        else:
            # Copy: DummyVecEnv keeps a reference to the array, and the caller's array is its replay-buffer action.
            actions = np.array(actions, copy=True)
        self._executed_actions = actions
        self.venv.step_async(actions)

    def _guide_where_it_acts(self, actions: np.ndarray) -> np.ndarray:
        """:return: the actions to execute: the guide's for the sub-envs whose episodes are within their horizon"""
        if self._permit is not None and not self._permit.take_step():
            # Nobody will store what the guide would execute: the episodes under way go on without it.
            self.episode_horizons[:] = 0
            self._update_guide_window()
            return np.array(actions, copy=True)
        if self._last_obs is None:
            raise RuntimeError("JSRLVecEnvWrapper.step_async was called before reset()")
        # A new array, of the action space's shape and type: executed as it is where the guide acts everywhere.
        guide_actions = self.guide_adapter.act(self._last_obs)
        # One sub-env with guide steps left is a sub-env the guide acts in.
        guide_acting = self._guide_everywhere if self.num_envs == 1 else self._step_count < self._guide_until
        if guide_acting is self._guide_everywhere or guide_acting.all():
            self.guide_acting = self._guide_everywhere
            return guide_actions
        actions = np.array(actions, copy=True)
        actions[guide_acting] = guide_actions[guide_acting]
        self.guide_acting = guide_acting
        return actions

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        assert self._executed_actions is not None
        # Who acted, as Python bools: the two common cases without a numpy call.
        if self.guide_acting is self._learner_everywhere:
            guide_acting = self._learner_flags
        elif self.guide_acting is self._guide_everywhere:
            guide_acting = self._guide_flags
        else:
            guide_acting = self.guide_acting.tolist()
        executed_actions = self._executed_actions
        # By index: iterating over an array ends in an IndexError, whose message numpy formats at some cost.
        for i, (info, guide_acted) in enumerate(zip(infos, guide_acting, strict=True)):
            info["guide_acted"] = guide_acted
            info["executed_action"] = executed_actions[i]
        self._step_count += 1
        if self._guide_steps_left > 0:
            self._guide_steps_left -= 1
            self.guide_steps += sum(guide_acting)
        if True in dones.tolist():
            done_indices = np.flatnonzero(dones)
            self._start_episodes(done_indices)
            obs = self._roll_in(obs, done_indices)
        if self._hidden_roll_in is not None:
            for i, info in enumerate(infos):
                if self._roll_in_episodes[i]:
                    info["roll_in_episodes"], self._roll_in_episodes[i] = self._roll_in_episodes[i], []
        # With auto-reset, ``obs`` of a finished sub-env is already the first observation of its next episode.
        self._last_obs = obs
        return obs, rewards, dones, infos

    def _roll_in(self, obs: VecEnvObs, env_indices: np.ndarray, permitted: bool | None = None) -> VecEnvObs:
        """
        Hidden roll-in: the new episodes of these sub-envs start, for the caller, where the guide leaves them.

        :param permitted: whether the guide may act (else these episodes are the learner's alone); ``None``: as the
            step permit says
        """
        if self._hidden_roll_in is None or not (self.episode_horizons[env_indices] > 0).any():
            return obs
        if permitted is None:
            permitted = self._permit is None or self._permit.take_step()
        if not permitted:
            self.episode_horizons[env_indices] = 0
            self._update_guide_window()
            return obs
        obs, horizons, ended, steps = self._hidden_roll_in.run(
            obs, env_indices, self.episode_horizons[env_indices], self._next_horizons
        )
        self.guide_steps += steps
        # The guide's steps are behind each episode: step_async sees episode_steps >= episode_horizons, the learner's.
        self.episode_horizons[env_indices] = horizons
        self._episode_first_steps[env_indices] = self._step_count - horizons
        self._update_guide_window()
        for i, infos in zip(env_indices.tolist(), ended, strict=True):
            self._roll_in_episodes[i] += infos
        return obs


def _read_only(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


def find_jsrl_wrapper(venv: VecEnv) -> JSRLVecEnvWrapper | None:
    """
    :param venv: a VecEnv, possibly wrapped several times
    :return: the first :class:`JSRLVecEnvWrapper` in its wrapper stack, or ``None``
    """
    return unwrap_vec_wrapper(venv, JSRLVecEnvWrapper)
