# QT-Opt + Jump-Start RL (sb3-jsrl) in the RL Baselines3 Zoo's format, the JSRL paper's grasping system (Section 6.2);
# see sac_jsrl.yml for how the keys work and docs/qtopt.md for the algorithm.
#   jsrl-zoo train --algo qtopt_jsrl --env sb3_jsrl/KukaGrasp-v1
#   jsrl-zoo train --algo qtopt_jsrl --env MountainCarContinuous-v0

# The energy-pumping controller as guide, as sac_jsrl.yml's entry. Huber loss (the rewards are not 0/1).
MountainCarContinuous-v0:
  n_timesteps: !!float 30000
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-3
  buffer_size: 50000
  batch_size: 256
  learning_starts: 1000
  gamma: 0.99
  tau: 0.005
  exploration_epsilon: 0.1
  policy_kwargs: "dict(net_arch=[256, 256])"
  vec_env_wrapper:
    - sb3_jsrl.JSRLVecEnvWrapper:
        guide: mountain_car
  callback:
    - sb3_jsrl.zoo.ZooJSRLCallback:
        n_stages: 5
        n_horizon_episodes: 10
        eval_freq: 1000
        n_eval_episodes: 5
        verbose: 1

# Grasping from 48x48 camera images with the privileged scripted expert as guide, as sac_jsrl.yml's Kuka entries
# (same budget, buffer, batch and curriculum). The QT-Opt paper's grasping settings: discount 0.9, 0/1 rewards, the
# cross-entropy loss, CEM with 2 iterations of 64 samples and 6 elites (QTOpt's defaults). Not tuned here:
# benchmarks/qtopt.py measures its cost per step, not its success.
sb3_jsrl/KukaGrasp-v0: &kuka
  n_timesteps: !!float 20000
  policy: 'CnnPolicy'
  buffer_size: 20000
  batch_size: 128
  learning_rate: !!float 3e-4
  learning_starts: 200
  gamma: 0.9
  tau: 0.01
  train_freq: 1
  gradient_steps: 1
  loss: 'cross_entropy'
  exploration_epsilon: 0.1
  vec_env_wrapper:
    - sb3_jsrl.JSRLVecEnvWrapper:
        guide: kuka_expert
  callback:
    - sb3_jsrl.zoo.ZooJSRLCallback:
        n_stages: 5
        n_horizon_episodes: 20
        eval_freq: 1000
        n_eval_episodes: 10
        verbose: 1

sb3_jsrl/KukaInstanceGrasp-v0: *kuka
sb3_jsrl/KukaGrasp-v1: *kuka
sb3_jsrl/KukaInstanceGrasp-v1: *kuka
sb3_jsrl/KukaGrasp-v2: *kuka
sb3_jsrl/KukaInstanceGrasp-v2: *kuka
