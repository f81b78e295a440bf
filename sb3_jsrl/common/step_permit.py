"""The handshake between JSRLCallback and the training env's JSRLVecEnvWrapper: the guide acts only where the callback
will see what it did."""

from stable_baselines3.common.base_class import BaseAlgorithm


class StepPermit:
    """
    Permission for the guide to act, granted by a recording callback one step (or one reset) at a time and taken by
    the wrapper just before the guide would act. A visible guide step is granted only when the callback will store
    its executed action; a hidden roll-in only while ``learn`` runs. Nothing is granted once the learner's ``learn``
    call that created the permit is over (a later ``learn`` sets a new ``start_time``), nor after :meth:`close`.

    A reset is never a step of ``learn`` (SB3 resets the training env before callbacks start): a reset the callback
    did not ask for (:meth:`grant_reset`), such as ``evaluate_policy``'s after a ``learn`` that ended with an exception,
    withdraws the step granted last, so the guide does not act again.

    :param model: the learner whose ``learn`` call this permit belongs to
    """

    __slots__ = ("_model", "_reset", "_start_time", "_step")

    def __init__(self, model: BaseAlgorithm) -> None:
        self._model = model
        self._start_time: float | None = model.start_time
        self._step = False
        self._reset = False

    def grant_step(self) -> None:
        """The guide may act on the next step."""
        self._step = True

    def grant_reset(self) -> None:
        """The guide may roll in at the next reset (the callback's own restart of the episodes)."""
        self._reset = True

    def withdraw(self) -> None:
        """Nothing granted until the next grant."""
        self._step = self._reset = False

    def close(self) -> None:
        """``learn`` is over: nothing is granted again."""
        self._start_time = None
        self.withdraw()

    def take_step(self) -> bool:
        """:return: whether the guide may act on this step (the grant is used up)"""
        granted = self._step and self._model.start_time == self._start_time
        self._step = False
        return granted

    def take_reset(self) -> bool:
        """:return: whether the guide may roll in at this reset (every grant is used up)"""
        granted = self._reset and self._model.start_time == self._start_time
        self.withdraw()
        return granted
