# The example sweep of examples/sweep_lock.py: DQN alone, with JSRL and with JSRL-Random on the 8-step lock, 3 seeds.
#   sb3-jsrl sweep run examples/sweep_lock.yml --storage runs/sweep_lock && sb3-jsrl sweep report runs/sweep_lock
name: sweep_lock
budget: 10000                     # environment steps per trial, guide steps included
eval: {freq: 1000, episodes: 10}  # the learner alone, deterministic, on a separate env
seeds: [0, 1, 2]
tasks:
  lock8: {env: sb3_jsrl/CombinationLock-v0, env_kwargs: {horizon: 8}, score_range: [0, 1]}
methods:
  dqn:  {algo: dqn, hyperparams: {learning_starts: 500, exploration_fraction: 0.2}}
  jsrl: {algo: dqn, hyperparams: {learning_starts: 500, exploration_fraction: 0.2},
         jsrl: {guide: "combination_lock?epsilon=0.1&seed={seed}", n_stages: 4, eval_freq: 500, n_horizon_episodes: 20}}
  jsrl_random: {algo: dqn, hyperparams: {learning_starts: 500, exploration_fraction: 0.2},
                jsrl: {guide: "combination_lock?epsilon=0.1&seed={seed}", strategy: random, n_stages: 4, n_horizon_episodes: 20}}
