# Table 2 of Uchendu et al. (2023) at CPU scale: indiscriminate grasping (sb3_jsrl/KukaGrasp-v1, 48x48 RGB images,
# the discrete action set) with BC guides from 20 and 200 expert demonstrations, which are not put in the buffer.
# v1, not v2: the grid started before v2 left out pybullet_data's object with only NaN vertices (docs/kuka.md);
# on v1 1 episode in 180 holds it, drawn as nothing: in the images a tray of four objects.
# The learner is SB3's DQN CnnPolicy: QT-Opt is Q-learning from images with its maximisation done by CEM over
# continuous actions; over the env's 9 discrete actions the maximisation is exact, so DQN is the same method without
# CEM, and SAC's CNN updates run at ~5 steps/s here against DQN's ~50-80 (docs/kuka.md): 100k steps take 20-35 min.
# BC alone (the table's BC column) is the guide's own success, printed by `sb3-jsrl bc --eval-episodes 100` below.
# 40 trials x 100k steps, 20-27 core-hours. Demonstrations and guides first, from the repository root:
#   export MINARI_DATASETS_PATH=runs/minari
#   for N in 20 200; do
#     sb3-jsrl collect --env sb3_jsrl/KukaGrasp-v1 --env-kwargs '{"action_type": "discrete"}' --policy expert \
#       --episodes $N --dataset-id jsrl/kuka-grasp-v1/expert-discrete-$N-v0 --seed 100000
#     sb3-jsrl bc --dataset jsrl/kuka-grasp-v1/expert-discrete-$N-v0 --out runs/guides/kuka_grasp_bc_$N.pt --seed 0 \
#       --validation-fraction 0 --epochs 20 \
#       --eval-env sb3_jsrl/KukaGrasp-v1 --eval-env-kwargs '{"action_type": "discrete"}' --eval-episodes 100
#   done
# (20 epochs on all the data: with the CLI's early stopping the 20-demo guide kept its first epoch, 0 of 100 grasps,
# and the 200-demo one its third, 7 of 100; 20 epochs without a validation split gave 28 of 100 from 20 demos)
# (demonstration seeds from 100000 on, apart from the evaluation envs' seed + 10000 and seed + 20000), then:
#   sb3-jsrl sweep run experiments/kuka.yml --storage runs/kuka
#   sb3-jsrl sweep report runs/kuka
name: kuka
budget: 100000
eval: {freq: 5000, episodes: 20}
# 5 seeds: with the paper's 3, an out-of-grid seed of JSRL-Random (99) ended far below the 3-seed interval
# (docs/reproduction.md); the main cells run seeds 3 and 4 first, then the variants.
seeds: [0, 1, 2, 3, 4]
tasks:
  grasp: {env: sb3_jsrl/KukaGrasp-v1, env_kwargs: {action_type: discrete}, score_range: [0, 1]}
methods:
  # gamma 0.9, not SB3's 0.99: with 0.99 the trained learners valued every move at 0.67-0.97 and the grasp at 0.20
  # and never grasped alone (0.00 on 100 episodes); DQN's maximisation bias, bootstrapped through an image that does
  # not show the 15-step time limit, compounds over an effective horizon of 100 steps (docs/reproduction.md).
  dqn: &dqn
    algo: dqn
    policy: CnnPolicy
    hyperparams: {gamma: 0.9, buffer_size: 100000, learning_starts: 1000, train_freq: 4, target_update_interval: 1000,
                  exploration_fraction: 0.1, exploration_final_eps: 0.05}
  # The guide's 100 episodes (the paper's) set H1 and the first stage target: on 20, a 0.26 guide measured 0.35, a
  # target the pair could not reach (docs/reproduction.md); 100 episodes of ~10 steps cost seconds.
  jsrl_20: {<<: *dqn, jsrl: &jsrl {guide: "bc:runs/guides/kuka_grasp_bc_20.pt", eval_freq: 5000, n_eval_episodes: 20,
                                   n_horizon_episodes: 100}}
  jsrl_random_20: {<<: *dqn, jsrl: {<<: *jsrl, strategy: random}}
  jsrl_200: {<<: *dqn, jsrl: &jsrl200 {<<: *jsrl, guide: "bc:runs/guides/kuka_grasp_bc_200.pt"}}
  jsrl_random_200: {<<: *dqn, jsrl: {<<: *jsrl200, strategy: random}}
  # The stage rule's best from the pair's own first moving average instead of the guide's return (docs/algorithm.md):
  # with the guide's, JSRL's first stage held for all 100k steps (docs/reproduction.md, Table 2).
  jsrl_20_pair_best: {<<: *dqn, jsrl: {<<: *jsrl, best_from_guide: false}}
  jsrl_200_pair_best: {<<: *dqn, jsrl: {<<: *jsrl200, best_from_guide: false}}
  # The paper's grasping runs judge a stage every 1k steps; at 5k the nine stages before h = 0, three evaluations
  # each, need 135k steps, more than the budget, even if each passed at its first full window (docs/reproduction.md).
  jsrl_20_eval1k: {<<: *dqn, jsrl: {<<: *jsrl, eval_freq: 1000}}
