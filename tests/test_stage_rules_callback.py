"""The stage rules through the real JSRLCallback: a coin-flip env whose success the test controls and a learner that
never trains, so each stage's success rate is known exactly (docs/benchmarks.md simulates the same without SB3)."""

import numpy as np
import pytest
from coin_env import CoinEnv
from stable_baselines3 import DQN
from stable_baselines3.common.monitor import Monitor

from sb3_jsrl import JSRLCallback
from sb3_jsrl.schedules import Curriculum, MovingAverageRule, SequentialTestRule

HORIZONS = [9, 8, 7, 6, 5, 4, 3, 2, 1, 0]  # ten stages over 10-step episodes
EVAL_FREQ = 10  # one evaluation every 10 env steps: 60 evaluations in 600 steps


def run(needs_guide_steps: int, schedule: Curriculum | None = None, seed: int = 0) -> int:
    """
    :return: the stage reached after 60 evaluations of 10 episodes, by a pair whose guide succeeds half the time
    """
    probe = DQN("MlpPolicy", CoinEnv(), learning_starts=10**9, policy_kwargs={"net_arch": [8]}, seed=seed)
    # The untrained learner plays one action on the constant observation; the guide plays the other.
    learner_action = int(probe.predict(np.zeros(1, dtype=np.float32), deterministic=True)[0])
    make = lambda: CoinEnv(success=0.5, guide_action=1 - learner_action, needs_guide_steps=needs_guide_steps)  # noqa: E731
    model = DQN("MlpPolicy", make(), learning_starts=10**9, policy_kwargs={"net_arch": [8]}, seed=seed)
    model.policy.load_state_dict(probe.policy.state_dict())
    eval_env = Monitor(make())
    eval_env.reset(seed=seed + 1)
    guide = lambda obs: np.full(len(obs), 1 - learner_action)  # noqa: E731
    options = {"schedule": schedule} if schedule is not None else {"horizons": HORIZONS}
    callback = JSRLCallback(guide=guide, eval_env=eval_env, eval_freq=EVAL_FREQ, n_eval_episodes=10, verbose=0, **options)
    model.learn(60 * EVAL_FREQ, callback=callback)
    return model.jsrl_state["curriculum"]["stage"]


def test_a_pair_as_good_as_the_guide_reaches_the_last_stage_with_the_default_rule():
    assert run(needs_guide_steps=0) == len(HORIZONS) - 1
    assert run(needs_guide_steps=0, schedule=Curriculum(horizons=HORIZONS, rule=SequentialTestRule())) == len(HORIZONS) - 1


def test_a_pair_that_collapses_to_a_third_of_the_guide_holds_at_that_stage():
    # Stages 0-4 give the guide at least 5 steps: the pair succeeds half the time; from stage 5 (h = 4), a sixth.
    assert run(needs_guide_steps=5) == 5


def test_the_paper_rule_stalls_on_the_same_pair():
    # 0.1's rule (window 3, 5%, a window per stage): about 5% of such runs reach the last stage (docs/benchmarks.md).
    paper = Curriculum(horizons=HORIZONS, rule=MovingAverageRule(window=3, tolerance=0.05, per_stage_window=True))
    assert run(needs_guide_steps=0, schedule=paper) < len(HORIZONS) - 1


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_the_default_rule_holds_the_collapse_on_other_seeds(seed):
    assert run(needs_guide_steps=5, seed=seed) == 5
