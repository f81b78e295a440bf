# DDPG + Jump-Start RL (sb3-jsrl) in the RL Baselines3 Zoo's format; see sac_jsrl.yml for how the keys work.
#   jsrl-zoo train --algo ddpg_jsrl --env MountainCarContinuous-v0

# The zoo's DDPG settings (300k steps with Ornstein-Uhlenbeck noise there); the energy-pumping guide shows the
# way to the goal, so a tenth of the budget is given here.
MountainCarContinuous-v0:
  n_timesteps: !!float 30000
  policy: 'MlpPolicy'
  noise_type: 'ornstein-uhlenbeck'
  noise_std: 0.5
  gradient_steps: 1
  train_freq: 1
  learning_rate: !!float 1e-3
  batch_size: 256
  policy_kwargs: "dict(net_arch=[400, 300])"
  vec_env_wrapper:
    - sb3_jsrl.JSRLVecEnvWrapper:
        guide: mountain_car
  callback:
    - sb3_jsrl.zoo.ZooJSRLCallback:
        n_stages: 5
        n_guide_episodes: 10
        eval_freq: 1000
        n_eval_episodes: 5
        verbose: 1
