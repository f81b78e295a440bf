# On-policy JSRL (hidden roll-in) on the combination lock: PPO and A2C alone, with JSRL and with JSRL-Random.
# The budget and the curve count total environment steps, the guide's roll-in steps included.
#   sb3-jsrl sweep run experiments/on_policy_lock.yml --storage runs/on_policy_lock
#   sb3-jsrl sweep report runs/on_policy_lock
name: on_policy_lock
budget: 30000
eval: {freq: 1000, episodes: 1}   # the lock and the deterministic learner are deterministic: one episode is exact
seeds: [0, 1, 2, 3, 4]
tasks:
  lock8: {env: sb3_jsrl/CombinationLock-v0, env_kwargs: {horizon: 8}, score_range: [0, 1]}
  lock12: {env: sb3_jsrl/CombinationLock-v0, env_kwargs: {horizon: 12}, score_range: [0, 1]}
methods:
  ppo: &ppo
    algo: ppo
    n_envs: 4
    hyperparams: {n_steps: 64, batch_size: 64, n_epochs: 10, learning_rate: 0.003, ent_coef: 0.01,
                  policy_kwargs: {net_arch: [16]}}
  # Few, large stages: with a hidden roll-in a stage of horizon h costs h guide steps per learner episode.
  ppo_jsrl: {<<: *ppo, jsrl: &jsrl {guide: "combination_lock?epsilon=0.1&seed={seed}", n_stages: 4, eval_freq: 500,
                                    n_horizon_episodes: 20}}
  ppo_jsrl_random: {<<: *ppo, jsrl: {<<: *jsrl, strategy: random}}
  a2c: &a2c
    algo: a2c
    n_envs: 4
    hyperparams: {n_steps: 16, learning_rate: 0.003, ent_coef: 0.01, policy_kwargs: {net_arch: [16]}}
  a2c_jsrl: {<<: *a2c, jsrl: *jsrl}
  a2c_jsrl_random: {<<: *a2c, jsrl: {<<: *jsrl, strategy: random}}
