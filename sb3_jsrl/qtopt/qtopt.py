"""QT-Opt (Kalashnikov et al., "QT-Opt: Scalable Deep Reinforcement Learning for Vision-Based Robotic Manipulation",
CoRL 2018, https://arxiv.org/abs/1806.10293) on SB3's off-policy machinery: Q-learning over a continuous action box,
the maximisation over actions, in acting and in the Bellman target, done by the cross-entropy method (CEM).

The update follows the paper's clipped double Q-learning with two lagged networks: the next action is the CEM argmax
of the target network, its value the minimum of the target network's and the lagged target network's ``Q`` at that
action (TF-Agents' ``QtOptAgent`` takes the minimum over two further copies, a third target network). One machine
does what the original spread over collectors and Bellman updaters (docs/qtopt.md)."""

from typing import Any, ClassVar, Literal, TypeVar

import numpy as np
import torch as th
import torch.nn.functional as F
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.preprocessing import preprocess_obs
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import get_parameters_by_name, polyak_update

from sb3_jsrl.qtopt.policies import CnnPolicy, MlpPolicy, MultiInputPolicy, QNetwork, QTOptPolicy

SelfQTOpt = TypeVar("SelfQTOpt", bound="QTOpt")

#: The TD losses: ``"huber"`` (TF-Agents' default, DQN's) on any rewards; ``"cross_entropy"`` (the QT-Opt paper's) for
#: rewards in [0, 1], with ``Q = sigmoid(output)`` and its targets clipped to [0, 1].
LOSSES = ("huber", "cross_entropy")
CEM_PARAMETERS = ("cem_iterations", "cem_samples", "cem_elites")


def _check_action_space(action_space: spaces.Space) -> None:
    if not isinstance(action_space, spaces.Box):
        raise TypeError(
            f"QT-Opt maximises Q over a continuous action box (Box action spaces), got {action_space}; for Discrete "
            "actions use DQN / QR-DQN"
        )
    if not (np.all(np.isfinite(action_space.low)) and np.all(np.isfinite(action_space.high))):
        raise ValueError(f"QT-Opt needs finite action bounds (the CEM searches the box between them), got {action_space}")


class QTOpt(OffPolicyAlgorithm):
    """
    QT-Opt for Box actions: one Q network ``Q(s, a)``, no actor. Actions are the CEM argmax of ``Q`` (with probability
    ``exploration_epsilon`` a uniformly random action instead, while training); targets are
    ``r + gamma (1 - done) min(Q_target, Q_lagged)(s', a*)`` with ``a*`` the CEM argmax of ``Q_target`` at ``s'``.

    :param policy: ``"MlpPolicy"``, ``"CnnPolicy"``, ``"MultiInputPolicy"`` or a :class:`QTOptPolicy` subclass
    :param env: the environment
    :param learning_rate: learning rate of Adam, or a schedule of the progress remaining
    :param buffer_size: size of the replay buffer
    :param learning_starts: steps of uniformly random actions before training starts
    :param batch_size: minibatch size
    :param tau: Polyak coefficient of the target network
    :param gamma: discount (QT-Opt paper, grasping: 0.9)
    :param train_freq: training frequency, as SB3's
    :param gradient_steps: gradient steps per training round, as SB3's
    :param replay_buffer_class: as SB3's (HER, sb3_jsrl's offline-mixed buffers, ...)
    :param replay_buffer_kwargs: as SB3's
    :param optimize_memory_usage: as SB3's
    :param n_steps: as SB3's (n-step returns)
    :param target_lag_interval: every this many updates the lagged target becomes a copy of the target, so it lags
        between 0 and ``target_lag_interval`` updates behind it
    :param loss: ``"huber"`` or ``"cross_entropy"`` (see :data:`LOSSES`)
    :param exploration_epsilon: probability of a uniformly random action per env step while training, in [0, 1]
        (TF-Agents' default: 0.1)
    :param cem_exploration: draw the CEM's candidates afresh at every training step (the CEM's own noise explores);
        ``False`` acts with the seeded, deterministic argmax, so that ``exploration_epsilon`` is the only noise
    :param cem_iterations: CEM iterations (QT-Opt paper: 2)
    :param cem_samples: CEM candidates per iteration (QT-Opt paper: 64)
    :param cem_elites: candidates the CEM's Gaussian is fitted to (QT-Opt paper: 6)
    :param max_grad_norm: the maximum norm of the gradient (clipping), as DQN's
    :param stats_window_size: as SB3's
    :param tensorboard_log: as SB3's
    :param policy_kwargs: keyword arguments of the policy (``net_arch``, ``activation_fn``, ``cem_seed``, ...)
    :param verbose: as SB3's
    :param seed: as SB3's
    :param device: as SB3's
    :param _init_setup_model: as SB3's
    :raises TypeError: for an action space that is not Box
    :raises ValueError: for Box actions without finite bounds, an unknown loss, or bad exploration or CEM settings
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "CnnPolicy": CnnPolicy,
        "MultiInputPolicy": MultiInputPolicy,
    }
    policy: QTOptPolicy
    q_net: QNetwork
    q_net_target: QNetwork
    q_net_lagged: QNetwork

    def __init__(
        self,
        policy: str | type[QTOptPolicy],
        env: GymEnv | str | None,
        learning_rate: float | Schedule = 3e-4,
        buffer_size: int = 1_000_000,
        learning_starts: int = 100,
        batch_size: int = 256,
        tau: float = 0.005,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        n_steps: int = 1,
        target_lag_interval: int = 100,
        loss: Literal["huber", "cross_entropy"] = "huber",
        exploration_epsilon: float = 0.1,
        cem_exploration: bool = True,
        cem_iterations: int = 2,
        cem_samples: int = 64,
        cem_elites: int = 6,
        max_grad_norm: float = 10.0,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        if loss not in LOSSES:
            raise ValueError(f"loss must be one of {LOSSES}, got {loss!r}")
        if not (isinstance(exploration_epsilon, (float, int)) and 0.0 <= exploration_epsilon <= 1.0):
            raise ValueError(f"exploration_epsilon must be a probability in [0, 1], got {exploration_epsilon!r}")
        if isinstance(target_lag_interval, bool) or not isinstance(target_lag_interval, int) or target_lag_interval < 1:
            raise ValueError(f"target_lag_interval must be a positive whole number of updates, got {target_lag_interval!r}")
        given_twice = sorted(set(CEM_PARAMETERS) & set(policy_kwargs or {}))
        if given_twice:
            raise ValueError(f"Give {given_twice} as QTOpt's own arguments, not in policy_kwargs")
        if getattr(env, "action_space", None) is not None:
            # Before SB3's constructor, which asserts finite bounds (an AssertionError, not a ValueError).
            _check_action_space(env.action_space)  # type: ignore[union-attr]
        super().__init__(
            policy,
            env,  # type: ignore[arg-type]
            learning_rate,
            buffer_size,
            learning_starts,
            batch_size,
            tau,
            gamma,
            train_freq,
            gradient_steps,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            optimize_memory_usage=optimize_memory_usage,
            n_steps=n_steps,
            policy_kwargs=policy_kwargs,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            seed=seed,
            sde_support=False,
            support_multi_env=True,
            supported_action_spaces=(spaces.Box,),
        )
        self.target_lag_interval = target_lag_interval
        self.loss = loss
        self.exploration_epsilon = float(exploration_epsilon)
        self.cem_exploration = bool(cem_exploration)
        self.cem_iterations = cem_iterations
        self.cem_samples = cem_samples
        self.cem_elites = cem_elites
        self.max_grad_norm = max_grad_norm
        if _init_setup_model:
            self._setup_model()

    def _setup_model(self) -> None:
        _check_action_space(self.action_space)
        # The CEM settings are the algorithm's arguments and the policy's (a policy acts alone, e.g. as a guide).
        self.policy_kwargs = {**self.policy_kwargs, **{name: getattr(self, name) for name in CEM_PARAMETERS}}
        super()._setup_model()
        self.q_net = self.policy.q_net
        self.q_net_target = self.policy.q_net_target
        self.q_net_lagged = self.policy.q_net_lagged
        # Running statistics (batch norm) are copied to the targets, as SB3's DQN does (SB3 issue #996).
        self.batch_norm_stats = get_parameters_by_name(self.q_net, ["running_"])
        self.batch_norm_stats_target = get_parameters_by_name(self.q_net_target, ["running_"])

    def _bootstrap_values(self, next_observations: Any) -> th.Tensor:
        """``min(Q_target, Q_lagged)(s', a*)`` with ``a*`` the CEM argmax of ``Q_target``: one encoding per network, of
        observations preprocessed once."""
        preprocessed = preprocess_obs(next_observations, self.observation_space, self.policy.normalize_images)
        next_actions, target_values = self.policy.maximise(
            self.q_net_target, self.q_net_target.preprocessed_embedding(preprocessed)
        )
        lagged_embedding = self.q_net_lagged.preprocessed_embedding(preprocessed)
        lagged_values = self.q_net_lagged.fused_values(lagged_embedding, next_actions).squeeze(-1)
        return th.minimum(target_values, lagged_values).unsqueeze(-1)

    def _update_targets(self) -> None:
        if self._n_updates % self.target_lag_interval == 0:
            polyak_update(self.q_net_target.parameters(), self.q_net_lagged.parameters(), 1.0)
            polyak_update(self.q_net_target.buffers(), self.q_net_lagged.buffers(), 1.0)
        polyak_update(self.q_net.parameters(), self.q_net_target.parameters(), self.tau)
        polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)

    def train(self, gradient_steps: int, batch_size: int = 256) -> None:
        """
        SB3's training round: ``gradient_steps`` updates of ``Q`` on batches of the replay buffer, each followed by the
        target networks' updates.

        :param gradient_steps: number of updates
        :param batch_size: minibatch size
        """
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        assert self.replay_buffer is not None
        losses, q_values, targets = [], [], []
        cross_entropy = self.loss == "cross_entropy"
        for _ in range(gradient_steps):
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma
            if cross_entropy and not bool(((replay_data.rewards >= 0.0) & (replay_data.rewards <= 1.0)).all()):
                raise ValueError(
                    "loss='cross_entropy' needs rewards in [0, 1] (Q is a probability, as the QT-Opt paper's 0/1 grasp "
                    f"rewards), got rewards from {replay_data.rewards.min().item()} to {replay_data.rewards.max().item()}: "
                    "use loss='huber'"
                )
            with th.no_grad():
                next_values = self._bootstrap_values(replay_data.next_observations)
                if cross_entropy:
                    next_values = th.sigmoid(next_values)
                target = replay_data.rewards + (1.0 - replay_data.dones) * discounts * next_values
                if cross_entropy:
                    target = target.clamp(0.0, 1.0)
            current = self.q_net(replay_data.observations, replay_data.actions)
            if cross_entropy:
                loss = F.binary_cross_entropy_with_logits(current, target)
                current = th.sigmoid(current)
            else:
                loss = F.smooth_l1_loss(current, target)
            self.policy.optimizer.zero_grad()
            loss.backward()
            th.nn.utils.clip_grad_norm_(self.q_net.parameters(), self.max_grad_norm)
            self.policy.optimizer.step()
            self._n_updates += 1
            self._update_targets()
            losses.append(loss.item())
            q_values.append(current.mean().item())
            targets.append(target.mean().item())
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/loss", np.mean(losses))
        self.logger.record("train/q_value", np.mean(q_values))
        self.logger.record("train/target_q_value", np.mean(targets))

    def _on_step(self) -> None:
        self.logger.record("rollout/exploration_rate", self.exploration_epsilon)

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """
        The CEM argmax of ``Q``; unless ``deterministic``, with fresh CEM noise (``cem_exploration``) and, per
        observation with probability ``exploration_epsilon``, a uniformly random action instead.

        :param observation: an observation or a batch of them
        :param state: unused (no recurrent policies)
        :param episode_start: unused
        :param deterministic: the seeded CEM argmax, no exploration
        :return: the actions (in the env's bounds) and ``None``
        """
        seeded = deterministic or not self.cem_exploration
        actions, state = self.policy.predict(observation, state, episode_start, deterministic=seeded)
        if deterministic or self.exploration_epsilon == 0.0:
            return actions, state
        batch = actions.reshape(-1, *self.action_space.shape)  # type: ignore[misc]
        explore = np.random.rand(len(batch)) < self.exploration_epsilon
        for index in np.flatnonzero(explore):
            batch[index] = self.action_space.sample()
        return batch.reshape(actions.shape), state

    def learn(
        self: SelfQTOpt,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "QTOpt",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfQTOpt:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "q_net", "q_net_target", "q_net_lagged"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy", "policy.optimizer"], []
