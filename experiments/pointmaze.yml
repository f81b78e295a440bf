# Table 1 of Uchendu et al. (2023) at CPU scale: PointMaze Large (sparse reward, episodes end at the goal), with 1k,
# 10k and 100k noisy-expert transitions made locally, and one IQL guide trained offline on each dataset.
# Online, for the budget (total environment steps, guide steps included):
#   iql              the paper's IQL column: the same offline training (offline_pretrain), then fine-tuned online with
#                    25% of every batch from the dataset
#   jsrl_paper_rule  a fresh IQL learner (cold start, 25% offline batches) jump-started by the task's IQL guide, with
#                    the paper's settings: n = 10 stages, H1 from 100 guide episodes, a moving-average window of 5
#   jsrl_random      the same guide with JSRL-Random
#   sac              SAC from scratch, no data
# To be added when the schedules issue (#33) is on main: `jsrl`, the new default stage rule, beside the paper's
# (`jsrl: {<<: *jsrl, jsrl: {<<: *jsrl_options}}` without `window`); `n_horizon_episodes` is then `n_guide_episodes`.
# The stages are judged every 200 steps (the paper: every 10k of 1M): 10 stages x 5 evaluations = 50 evaluations,
# the fewest the paper's rule needs to reach h = 0, fit the 10k-step budget only so.
# The committed results (experiments/results/pointmaze/) were made with the spec as it was, kept beside them
# (experiments/results/pointmaze/pointmaze.yml: Medium and Large, 5 stages, window 3, 20 guide episodes).
# The offline figures (the IQL guide alone, BC on the same data) are docs/iql.md's benchmark (benchmarks/iql_pointmaze.py).
# Networks are [64, 64] throughout (the paper's are [256, 256]): an IQL update costs ~20 ms of CPU here.
# Core-hours (estimated): 3 tasks x 4 methods x 5 seeds = 60 trials of 10k steps, about 6 core-hours (the committed
# grid's 120 trials took about 12), 8 with the new-rule arm; the curriculum's 50 evaluations of 10 episodes (up to
# 800 steps each, no updates) add a few core-minutes per JSRL trial. One guide per task, made once by the commands below and used by
# every seed (a guide made again on another machine is not the same guide: run the whole grid behind one).
# Datasets and guides first, from the repository root (nothing is downloaded):
#   export MINARI_DATASETS_PATH=runs/minari
#   export OMP_NUM_THREADS=1   # torch on one thread: beside another job, two threads ran IQL's updates 10x slower here
#   for M in large; do for N in 1k:1000 10k:10000 100k:100000; do
#     D=jsrl/pointmaze-$M/noisy-${N%:*}-v0 G=runs/guides/iql_${M}_${N%:*}.zip   # what exists is kept (a rerun resumes)
#     [ -d "$MINARI_DATASETS_PATH/$D" ] || sb3-jsrl pointmaze --maze $M --transitions ${N#*:} --noise 0.2 \
#       --dataset-id $D --seed 0
#     [ -f "$G" ] || sb3-jsrl iql --dataset $D --out $G \
#       --gradient-steps 5000 --net-arch 64 64 --seed 0 --eval-env sb3_jsrl/PointMaze-v0 --eval-env-kwargs "{\"maze\": \"$M\"}"
#   done; done
# then, from the same folder (dataset ids and guide paths are resolved there):
#   sb3-jsrl sweep run experiments/pointmaze.yml --storage runs/pointmaze_v2
#   sb3-jsrl sweep report runs/pointmaze_v2
name: pointmaze
budget: 10000
eval: {freq: 1000, episodes: 10}
seeds: [0, 1, 2, 3, 4]
tasks:
  large_1k: &large {env: sb3_jsrl/PointMaze-v0, env_kwargs: {maze: large}, score_range: [0, 1],
                    vars: {dataset: jsrl/pointmaze-large/noisy-1k-v0}}
  large_10k: {<<: *large, vars: {dataset: jsrl/pointmaze-large/noisy-10k-v0}}
  large_100k: {<<: *large, vars: {dataset: jsrl/pointmaze-large/noisy-100k-v0}}
methods:
  iql:
    algo: iql
    policy: MultiInputPolicy
    hyperparams: &iql_hyperparams {expectile: 0.7, temperature: 3.0, offline_dataset: "{dataset}", offline_fraction: 0.25,
                                   learning_starts: 0, policy_kwargs: {net_arch: [64, 64]}}
    offline_pretrain: {dataset: "{dataset}", gradient_steps: 5000}
  jsrl_paper_rule: &jsrl
    algo: iql
    policy: MultiInputPolicy
    hyperparams: *iql_hyperparams
    base: iql
    jsrl: &jsrl_options {guide: "iql:runs/guides/iql_{task}.zip", n_stages: 10, window: 5, eval_freq: 200,
                         n_eval_episodes: 10, n_horizon_episodes: 100}
  jsrl_random: {<<: *jsrl, jsrl: {<<: *jsrl_options, strategy: random}}
  sac:
    algo: sac
    policy: MultiInputPolicy
    hyperparams: {learning_starts: 1000, policy_kwargs: {net_arch: [64, 64]}}
