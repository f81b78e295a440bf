# QR-DQN + Jump-Start RL (sb3-jsrl) in the RL Baselines3 Zoo's format; see sac_jsrl.yml for how the keys work.
#   jsrl-zoo train --algo qrdqn_jsrl --env sb3_jsrl/CombinationLock-v0

# The paper's lower-bound task (Theorem 4.1): 12 positions, 4 actions, so epsilon-greedy from scratch needs about
# 4 ** 12 episodes to see one reward. The guide is the lock's optimal policy with 5% random actions; the curriculum
# hands the learner one more position per stage (H1, measured as the guide's episode length, is the lock's horizon;
# 12 stages), with the paper's stage rule (the moving average of 2 evaluations within 5% of the best so far).
# DQN also learns off-policy from the guide's own steps.
sb3_jsrl/CombinationLock-v0:
  n_timesteps: !!float 30000
  policy: 'MlpPolicy'
  env_kwargs:
    horizon: 12
    n_actions: 4
    combination_seed: 0
  learning_rate: !!float 1e-3
  buffer_size: 50000
  batch_size: 64
  learning_starts: 500
  gamma: 0.99
  target_update_interval: 250
  train_freq: 4
  gradient_steps: 1
  exploration_fraction: 0.05
  exploration_final_eps: 0.1
  policy_kwargs: "dict(net_arch=[64, 64], n_quantiles=25)"
  vec_env_wrapper:
    - sb3_jsrl.JSRLVecEnvWrapper:
        guide: combination_lock?epsilon=0.05&seed=0
  callback:
    - sb3_jsrl.zoo.ZooJSRLCallback:
        n_guide_episodes: 10
        n_stages: 12
        eval_freq: 500
        n_eval_episodes: 10
        verbose: 1
