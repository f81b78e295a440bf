# IQL + Jump-Start RL (sb3-jsrl), the JSRL paper's own system (Table 1): the guide is IQL trained offline, the learner
# a fresh IQL agent (cold start) with 25% of every batch from the same offline data. See docs/iql.md.
#   jsrl-zoo train --algo iql_jsrl --env PointMaze_UMaze-v3 --gym-packages gymnasium_robotics --eval-env-kwargs continuing_task:False
# JSRL comes from the same two keys as in sac_jsrl.yml (vec_env_wrapper: the guide; callback: the curriculum).

# PointMaze (gymnasium-robotics), sparse reward, episodes end at the goal, as sac_jsrl.yml's entry. The data and the
# guide are made locally first (relative paths resolve against the working directory, like every zoo path):
#   sb3-jsrl pointmaze --maze umaze --transitions 10000 --noise 0.3 --dataset-id jsrl/pointmaze-umaze/noisy-v0 --seed 0
#   sb3-jsrl iql --dataset jsrl/pointmaze-umaze/noisy-v0 --out guides/pointmaze_umaze_iql.zip --gradient-steps 100000
# IQL settings: the IQL paper's for mazes (expectile 0.7, temperature 3.0), 3e-4 learning rates, batch 256, tau
# 0.005, gamma 0.99, two hidden layers of 256; offline_fraction 0.25 is the JSRL paper's mix.
PointMaze_UMaze-v3:
  env_kwargs:
    continuing_task: False
  n_timesteps: !!float 30000
  policy: 'MultiInputPolicy'
  buffer_size: 100000
  batch_size: 256
  learning_rate: !!float 3e-4
  learning_starts: 1000
  gamma: 0.99
  tau: 0.005
  expectile: 0.7
  temperature: 3.0
  offline_dataset: 'jsrl/pointmaze-umaze/noisy-v0'
  offline_fraction: 0.25
  policy_kwargs: "dict(net_arch=[256, 256])"
  vec_env_wrapper:
    - sb3_jsrl.JSRLVecEnvWrapper:
        guide: iql:guides/pointmaze_umaze_iql.zip
  callback:
    - sb3_jsrl.zoo.ZooJSRLCallback:
        n_stages: 5
        n_guide_episodes: 20
        eval_freq: 2000
        n_eval_episodes: 10
        verbose: 1
