# Figure 2 of Uchendu et al. (2023) at CPU scale: the naive way to start RL from a prior policy, a learner whose actor
# starts from the guide's weights (warm start, critic cold), against JSRL with the same guide, and SAC from scratch.
# PointMaze Medium (sparse reward, episodes end at the goal); the guide is BC on the 10k-transition noisy-expert
# dataset, with the learner's own [64, 64] actor and features extractor, so every actor weight is copied.
# learning_starts = eval freq = 1000: the first evaluation shows the warm-started actor before any update (SB3's SAC
# acts at random until learning_starts), the next ones whether it collapses once the cold critic trains it.
# The dataset and the guide first, from the repository root (nothing is downloaded):
#   export MINARI_DATASETS_PATH=runs/minari
#   sb3-jsrl pointmaze --maze medium --transitions 10000 --noise 0.2 --dataset-id jsrl/pointmaze-medium/noisy-10k-v0 --seed 0
#   sb3-jsrl bc --dataset jsrl/pointmaze-medium/noisy-10k-v0 --out runs/guides/bc_medium_10k.pt --net-arch 64 64 \
#     --seed 0 --eval-env sb3_jsrl/PointMaze-v0 --eval-env-kwargs '{"maze": "medium"}' --eval-episodes 50
# Core-hours: 15 trials of 20k SAC steps, 3-13 core-hours (12-52 minutes a trial, by the machine's load); the warm start
# of critic and actor and SAC with its entropy coefficient fixed (issue #37) are to be added as methods.
# then, from the same folder (the guide path is relative to the working directory):
#   sb3-jsrl sweep run experiments/warm_start.yml --storage runs/warm_start
#   sb3-jsrl sweep report runs/warm_start
name: warm_start
budget: 20000
eval: {freq: 1000, episodes: 10}
seeds: [0, 1, 2, 3, 4]
tasks:
  medium_10k: {env: sb3_jsrl/PointMaze-v0, env_kwargs: {maze: medium}, score_range: [0, 1],
               jsrl: {guide: "bc:runs/guides/bc_medium_10k.pt"}}
methods:
  sac: &sac
    algo: sac
    policy: MultiInputPolicy
    hyperparams: {learning_starts: 1000, policy_kwargs: {net_arch: [64, 64]}}
  # horizons [0]: the guide never acts; it only gives the learner its weights (JSRLCallback(warm_start=True)).
  warm_start: {<<: *sac, jsrl: {warm_start: true, horizons: [0], n_horizon_episodes: 5}}
  # H1 from the paper's 100 guide episodes (the committed results: 20, experiments/results/warm_start/warm_start.yml).
  jsrl: {<<: *sac, jsrl: {eval_freq: 1000, n_horizon_episodes: 100}}
