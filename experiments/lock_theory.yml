# The combination lock of Theorems 4.1 and 4.3 (Uchendu et al. 2023): how the steps DQN needs to open the lock grow
# with its length H, alone (SB3's random initialisation, or every Q-value initialised at 0 as in the theorem), with
# JSRL and with JSRL-Random behind a guide that covers the optimal policy (the combination, 10% random actions).
# A trial ends at the first evaluation in which the learner alone opens the lock in 9 of 10 episodes; trials that
# never do are censored at the budget.
#   sb3-jsrl sweep run experiments/lock_theory.yml --storage runs/lock_theory
#   python benchmarks/lock_theory_fit.py runs/lock_theory     (steps to open vs H, exponential and polynomial fits)
# Core-hours: 140 trials, about 0.6 (17 minutes on 2 free cores). Kept for the committed results; the second pass,
# with a combination per seed and the theorem's tie-breaking, is experiments/lock_theorem.yml.
name: lock_theory
budget: 50000
eval: {freq: 500, episodes: 10, stop_at_success: 0.9}
seeds: [0, 1, 2, 3, 4]
tasks:
  lock4: {env: sb3_jsrl/CombinationLock-v0, env_kwargs: {horizon: 4}, score_range: [0, 1]}
  lock6: {env: sb3_jsrl/CombinationLock-v0, env_kwargs: {horizon: 6}, score_range: [0, 1]}
  lock8: {env: sb3_jsrl/CombinationLock-v0, env_kwargs: {horizon: 8}, score_range: [0, 1]}
  lock10: {env: sb3_jsrl/CombinationLock-v0, env_kwargs: {horizon: 10}, score_range: [0, 1]}
  lock12: {env: sb3_jsrl/CombinationLock-v0, env_kwargs: {horizon: 12}, score_range: [0, 1]}
  lock16: {env: sb3_jsrl/CombinationLock-v0, env_kwargs: {horizon: 16}, score_range: [0, 1]}
  lock20: {env: sb3_jsrl/CombinationLock-v0, env_kwargs: {horizon: 20}, score_range: [0, 1]}
methods:
  # The demo's DQN (examples/combination_lock.py) for every method: SB3's default target_update_interval (10000)
  # would need H x 10000 steps before a value reaches the lock's first position, far beyond a CPU budget.
  dqn: &dqn
    algo: dqn
    hyperparams: {learning_starts: 500, train_freq: 4, target_update_interval: 250, exploration_fraction: 0.1,
                  exploration_final_eps: 0.05, learning_rate: 0.001, batch_size: 64, policy_kwargs: {net_arch: [64]}}
  dqn_zero_q: {<<: *dqn, policy: ZeroQHeadMlpPolicy}
  jsrl: {<<: *dqn, jsrl: &jsrl {guide: "combination_lock?epsilon=0.1&seed={seed}", eval_freq: 500, n_horizon_episodes: 20}}
  jsrl_random: {<<: *dqn, jsrl: {<<: *jsrl, strategy: random}}
