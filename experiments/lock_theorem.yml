# The combination lock of Theorems 4.1 and 4.3 (Uchendu et al. 2023), second pass (issue #37): the lock's combination
# is drawn per seed (combination_seed: "{seed}"; experiments/lock_theory.yml kept one combination, seed 0's
# [0 3 0 0 0 2 2 2 0 2 ...], for every seed and H), and the theorem's Q-learner breaks greedy ties uniformly at random
# (ZeroQUniformTieMlpPolicy; lock_theory.yml's dqn_zero_q broke them towards action 0, which that combination's zeros
# reward). A trial ends at the first evaluation in which the learner alone opens the lock in 9 of 10 episodes; trials
# that never do are censored at the budget.
# The two baselines that need no stage rule (dqn, dqn_theorem) ran first; the JSRL arms (the default stage rule of
# issue #33, and JSRL-Random) were added once that rule was on main and run into the same storage (finished trials
# are skipped).
# Core-hours: 7 H x 2 methods x 5 seeds = 70 trials, about 0.5 core-hours (a censored trial, 50k DQN steps, takes
# 2-4 core-minutes; lock_theory.yml's 140 trials took 17 minutes on 2 free cores); the JSRL arms add about 0.1.
#   sb3-jsrl sweep run experiments/lock_theorem.yml --storage runs/lock_theorem
#   sb3-jsrl sweep report runs/lock_theorem
#   python benchmarks/lock_theory_fit.py runs/lock_theorem
name: lock_theorem
budget: 50000
eval: {freq: 500, episodes: 10, stop_at_success: 0.9}
seeds: [0, 1, 2, 3, 4]
tasks:
  lock4: {env: sb3_jsrl/CombinationLock-v0, env_kwargs: {horizon: 4, combination_seed: "{seed}"}, score_range: [0, 1]}
  lock6: {env: sb3_jsrl/CombinationLock-v0, env_kwargs: {horizon: 6, combination_seed: "{seed}"}, score_range: [0, 1]}
  lock8: {env: sb3_jsrl/CombinationLock-v0, env_kwargs: {horizon: 8, combination_seed: "{seed}"}, score_range: [0, 1]}
  lock10: {env: sb3_jsrl/CombinationLock-v0, env_kwargs: {horizon: 10, combination_seed: "{seed}"}, score_range: [0, 1]}
  lock12: {env: sb3_jsrl/CombinationLock-v0, env_kwargs: {horizon: 12, combination_seed: "{seed}"}, score_range: [0, 1]}
  lock16: {env: sb3_jsrl/CombinationLock-v0, env_kwargs: {horizon: 16, combination_seed: "{seed}"}, score_range: [0, 1]}
  lock20: {env: sb3_jsrl/CombinationLock-v0, env_kwargs: {horizon: 20, combination_seed: "{seed}"}, score_range: [0, 1]}
methods:
  # The demo's DQN (examples/combination_lock.py), as in lock_theory.yml.
  dqn: &dqn
    algo: dqn
    hyperparams: {learning_starts: 500, train_freq: 4, target_update_interval: 250, exploration_fraction: 0.1,
                  exploration_final_eps: 0.05, learning_rate: 0.001, batch_size: 64, policy_kwargs: {net_arch: [64]}}
  dqn_theorem: {<<: *dqn, policy: ZeroQUniformTieMlpPolicy}
  # JSRL with the default stage rule (the sequential test of issue #33) and JSRL-Random, behind a 10%-noisy guide.
  jsrl: {<<: *dqn, jsrl: &jsrl {guide: "combination_lock?epsilon=0.1&seed={seed}", eval_freq: 500, n_guide_episodes: 100}}
  jsrl_random: {<<: *dqn, jsrl: {<<: *jsrl, strategy: random}}
