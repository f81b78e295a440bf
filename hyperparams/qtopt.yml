# QT-Opt without JSRL (sb3-jsrl's QTOpt in the RL Zoo's format): the baselines next to qtopt_jsrl.yml.
#   jsrl-zoo train --algo qtopt --env Pendulum-v1
#   jsrl-zoo train --algo qtopt --env sb3_jsrl/KukaGrasp-v1
# The JSRL paper's QT-Opt baseline had the demonstrations in its replay buffer: sb3_jsrl.data.prefill_replay_buffer
# does that from Python before learn (docs/qtopt.md).

# The settings of benchmarks/qtopt.py's learning curve (docs/qtopt.md), Huber loss.
Pendulum-v1:
  n_timesteps: !!float 20000
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-3
  buffer_size: 50000
  batch_size: 256
  learning_starts: 1000
  gamma: 0.99
  tau: 0.005
  exploration_epsilon: 0.1
  policy_kwargs: "dict(net_arch=[256, 256])"

# The settings of qtopt_jsrl.yml's Kuka entries, without the guide.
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

sb3_jsrl/KukaInstanceGrasp-v0: *kuka
sb3_jsrl/KukaGrasp-v1: *kuka
sb3_jsrl/KukaInstanceGrasp-v1: *kuka
sb3_jsrl/KukaGrasp-v2: *kuka
sb3_jsrl/KukaInstanceGrasp-v2: *kuka
