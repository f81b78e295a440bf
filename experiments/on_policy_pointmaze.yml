# On-policy JSRL (hidden roll-in) on PointMaze UMaze (sparse reward, episodes end at the goal) with a BC guide:
# PPO and A2C alone, with JSRL and with JSRL-Random. Budget and curve count total environment steps.
# The guide first (a noisy expert's 10k transitions, made locally; nothing is downloaded):
#   export MINARI_DATASETS_PATH=runs/minari
#   sb3-jsrl pointmaze --maze umaze --transitions 10000 --noise 0.5 --dataset-id jsrl/pointmaze-umaze/noisy-10k-v0 --seed 0
#   sb3-jsrl bc --dataset jsrl/pointmaze-umaze/noisy-10k-v0 --out runs/guides/pointmaze_umaze_bc.pt --seed 0 \
#     --eval-env sb3_jsrl/PointMaze-v0 --eval-env-kwargs '{"maze": "umaze"}' --eval-episodes 50
# then, from the same folder (the guide path is relative to the working directory):
#   sb3-jsrl sweep run experiments/on_policy_pointmaze.yml --storage runs/on_policy_pointmaze
#   sb3-jsrl sweep report runs/on_policy_pointmaze
name: on_policy_pointmaze
budget: 50000
eval: {freq: 2500, episodes: 10}
seeds: [0, 1, 2, 3, 4]
tasks:
  umaze: {env: sb3_jsrl/PointMaze-v0, env_kwargs: {maze: umaze}, score_range: [0, 1],
          jsrl: {guide: "bc:runs/guides/pointmaze_umaze_bc.pt"}}
methods:
  ppo: &ppo
    algo: ppo
    policy: MultiInputPolicy
    n_envs: 4
    hyperparams: {n_steps: 256, batch_size: 64, n_epochs: 10, learning_rate: 0.0003}
  ppo_jsrl: {<<: *ppo, jsrl: &jsrl {n_stages: 4, eval_freq: 2500, n_eval_episodes: 10, n_horizon_episodes: 20}}
  ppo_jsrl_random: {<<: *ppo, jsrl: {<<: *jsrl, strategy: random}}
  a2c: &a2c
    algo: a2c
    policy: MultiInputPolicy
    n_envs: 4
    hyperparams: {n_steps: 16}
  a2c_jsrl: {<<: *a2c, jsrl: *jsrl}
  a2c_jsrl_random: {<<: *a2c, jsrl: {<<: *jsrl, strategy: random}}
