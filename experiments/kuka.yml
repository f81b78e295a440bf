# Table 2 of Uchendu et al. (2023) at CPU scale, next grid (issue #37): indiscriminate grasping
# (sb3_jsrl/KukaGrasp-v2, 48x48 RGB images, the discrete action set) with BC guides from 20 and 200 expert
# demonstrations, which are not put in the JSRL learners' buffers. The committed results (experiments/results/kuka/)
# were made with the spec as it was, kept beside them (experiments/results/kuka/kuka.yml: KukaGrasp-v1, stages judged
# every 5k steps, and two variants of the stage rule).
# The learner is SB3's DQN CnnPolicy: QT-Opt is Q-learning from images with its maximisation done by CEM over
# continuous actions; over the env's 9 discrete actions the maximisation is exact. QT-Opt itself (issue #36) and the
# paper's fair baseline, the learner with the demonstrations pre-filled in its buffer, are to be added as methods
# when #36 is on main (`qtopt`, `qtopt_demos_20`, `dqn_demos_20` on continuous / discrete v2), and the JSRL arms then
# take the new default stage rule of #33 (plus the best of Geometric / DecayingCap / TimeCurriculum, picked on one
# seed outside the grid); `n_horizon_episodes` becomes `n_guide_episodes` there.
# The stages are judged every 1k steps, the paper's grasping interval (at 5k the nine stages before h = 0 need 135k
# steps, more than the budget, even if each passed at its first full window of 3).
# BC alone (the table's BC column) is the guide's own success, printed by `sb3-jsrl bc --eval-episodes 100` below:
# keep that output (runs/guides/*.txt) and commit it beside the results, the page has no other source for it.
# Core-hours: 5 methods x 5 seeds = 25 trials x 100k steps, 12-17 core-hours (a trial takes 30-40 minutes on one
# core). One guide per cell, made once by the commands below and used by every seed: run the whole grid behind the
# same runs/guides/ (the committed grid's seeds 3-4 ran behind guides made again on another machine).
# Demonstrations and guides first, from the repository root:
#   export MINARI_DATASETS_PATH=runs/minari
#   for N in 20 200; do
#     sb3-jsrl collect --env sb3_jsrl/KukaGrasp-v2 --env-kwargs '{"action_type": "discrete"}' --policy expert \
#       --episodes $N --dataset-id jsrl/kuka-grasp-v2/expert-discrete-$N-v0 --seed 100000
#     sb3-jsrl bc --dataset jsrl/kuka-grasp-v2/expert-discrete-$N-v0 --out runs/guides/kuka_grasp_v2_bc_$N.pt --seed 0 \
#       --validation-fraction 0 --epochs 20 \
#       --eval-env sb3_jsrl/KukaGrasp-v2 --eval-env-kwargs '{"action_type": "discrete"}' --eval-episodes 100 \
#       | tee runs/guides/kuka_grasp_v2_bc_$N.txt
#   done
# (20 epochs on all the data: with the CLI's early stopping the 20-demo guide kept its first epoch, 0 of 100 grasps)
# (demonstration seeds from 100000 on, apart from the evaluation envs' seed + 10000 and seed + 20000), then:
#   sb3-jsrl sweep run experiments/kuka.yml --storage runs/kuka_v2
#   sb3-jsrl sweep report runs/kuka_v2
name: kuka
budget: 100000
eval: {freq: 5000, episodes: 20}
seeds: [0, 1, 2, 3, 4]
tasks:
  grasp: {env: sb3_jsrl/KukaGrasp-v2, env_kwargs: {action_type: discrete}, score_range: [0, 1]}
methods:
  # gamma 0.9, not SB3's 0.99: with 0.99 the trained learners never grasped alone (experiments/results/kuka_gamma099/).
  dqn: &dqn
    algo: dqn
    policy: CnnPolicy
    hyperparams: {gamma: 0.9, buffer_size: 100000, learning_starts: 1000, train_freq: 4, target_update_interval: 1000,
                  exploration_fraction: 0.1, exploration_final_eps: 0.05}
  # The guide's 100 episodes (the paper's) set H1 and the first stage target.
  jsrl_20: {<<: *dqn, jsrl: &jsrl {guide: "bc:runs/guides/kuka_grasp_v2_bc_20.pt", eval_freq: 1000, n_eval_episodes: 20,
                                   n_horizon_episodes: 100}}
  jsrl_random_20: {<<: *dqn, jsrl: {<<: *jsrl, strategy: random}}
  jsrl_200: {<<: *dqn, jsrl: &jsrl200 {<<: *jsrl, guide: "bc:runs/guides/kuka_grasp_v2_bc_200.pt"}}
  jsrl_random_200: {<<: *dqn, jsrl: {<<: *jsrl200, strategy: random}}
