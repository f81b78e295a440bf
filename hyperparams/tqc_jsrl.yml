# TQC + Jump-Start RL (sb3-jsrl) in the RL Baselines3 Zoo's format.
#   jsrl-zoo train --algo tqc_jsrl --env MountainCarContinuous-v0
# JSRL comes from two keys, both with plain-YAML kwargs:
#   vec_env_wrapper: sb3_jsrl.JSRLVecEnvWrapper  -- the guide, given as a string (see docs/zoo.md); the zoo applies
#     it to the training and the evaluation envs, beneath VecNormalize / VecFrameStack / VecTransposeImage. Its
#     horizon stays 0 in the zoo's own evaluation env, so EvalCallback and best_model.zip judge the learner alone.
#   callback: sb3_jsrl.zoo.ZooJSRLCallback  -- the curriculum; it evaluates the combined policy on an env that
#     mirrors the training env (use sb3_jsrl.JSRLCallback instead to judge the returns of training episodes).

# The zoo's tuned TQC settings; the energy-pumping guide replaces the zoo's exploration tricks, so the learner does
# not have to find the goal by chance.
MountainCarContinuous-v0:
  n_timesteps: !!float 30000
  policy: 'MlpPolicy'
  learning_rate: !!float 3e-4
  buffer_size: 50000
  batch_size: 512
  ent_coef: 0.1
  train_freq: 32
  gradient_steps: 32
  gamma: 0.9999
  tau: 0.01
  learning_starts: 0
  use_sde: True
  policy_kwargs: "dict(log_std_init=-3.67, net_arch=[64, 64], use_expln=True)"
  vec_env_wrapper:
    - sb3_jsrl.JSRLVecEnvWrapper:
        guide: mountain_car
  callback:
    - sb3_jsrl.zoo.ZooJSRLCallback:
        n_stages: 5
        n_horizon_episodes: 10
        eval_freq: 1000
        n_eval_episodes: 5
        window: 3
        tolerance: 0.05
        verbose: 1
