# TQC + Jump-Start RL (sb3-jsrl) in the RL Baselines3 Zoo's format.
#   jsrl-zoo train --algo tqc_jsrl --env MountainCarContinuous-v0
# JSRL comes from two keys, both with plain-YAML kwargs:
#   vec_env_wrapper: sb3_jsrl.JSRLVecEnvWrapper  -- the guide, given as a string (see docs/zoo.md); the zoo applies
#     it to the training and the evaluation envs, beneath VecNormalize / VecFrameStack / VecTransposeImage. Its
#     horizon stays 0 in the zoo's own evaluation env, so EvalCallback and best_model.zip judge the learner alone.
#   callback: sb3_jsrl.zoo.ZooJSRLCallback  -- the curriculum; it evaluates the combined policy on an env that
#     mirrors the training env (use sb3_jsrl.JSRLCallback instead to judge the returns of training episodes).

# The zoo's tuned TQC settings (gSDE exploration included), with 30k instead of 50k steps; the guide is the energy-
# pumping controller (sb3_jsrl.common.scripted_guides.MountainCarEnergyGuide, return about 89). The learner reaches the
# goal alone within 30k steps, but gSDE explores this task well (rl_zoo3's own TQC entry needs no guide; docs/zoo.md).
MountainCarContinuous-v0:
  n_timesteps: !!float 30000
  policy: 'MlpPolicy'
  learning_rate: !!float 3e-4
  buffer_size: 50000
  batch_size: 512
  ent_coef: 0.1
  train_freq: 32
  gradient_steps: 32
  gamma: 0.9999
  tau: 0.01
  learning_starts: 0
  use_sde: True
  policy_kwargs: "dict(log_std_init=-3.67, net_arch=[64, 64], use_expln=True)"
  vec_env_wrapper:
    - sb3_jsrl.JSRLVecEnvWrapper:
        guide: mountain_car
  callback:
    - sb3_jsrl.zoo.ZooJSRLCallback:
        n_stages: 5
        n_guide_episodes: 10
        eval_freq: 1000
        n_eval_episodes: 5
        verbose: 1

# Grasping from 48x48 camera images (JSRL paper, Section 6.2), the privileged scripted expert as guide (95% success in about 6 steps over 100 seeded episodes, docs/kuka.md). H1 is measured from 20 expert episodes; evaluation every 1000 steps, as
# the paper's grasping runs, judged by the default stage rule (a sequential test; the paper's window of 3 is MovingAverageRule's).
# ent_coef starts at 0.01 (then tuned): episodes end at the grasp, and SAC's entropy bonus, about alpha * 3.5 per
# step at first, makes not grasping pay more than the grasp's reward of 1 while alpha is large (with the default
# 'auto', alpha 1.0, the learner learned to avoid grasping for the first 7k steps).
sb3_jsrl/KukaGrasp-v0: &kuka
  n_timesteps: !!float 20000
  policy: 'CnnPolicy'
  buffer_size: 20000
  batch_size: 128
  learning_rate: !!float 3e-4
  learning_starts: 200
  ent_coef: 'auto_0.01'
  gamma: 0.9
  tau: 0.01
  train_freq: 1
  gradient_steps: 1
  vec_env_wrapper:
    - sb3_jsrl.JSRLVecEnvWrapper:
        guide: kuka_expert
  callback:
    - sb3_jsrl.zoo.ZooJSRLCallback:
        n_stages: 5
        n_guide_episodes: 20
        eval_freq: 1000
        n_eval_episodes: 10
        verbose: 1

# Instance grasping: a fourth image channel marks the target; the expert grasps the target.
sb3_jsrl/KukaInstanceGrasp-v0: *kuka

# v1 and v2: the same tasks and spaces, drawn cheaper; v2 without the object whose mesh has only NaN vertices
# (docs/kuka.md).
sb3_jsrl/KukaGrasp-v1: *kuka
sb3_jsrl/KukaInstanceGrasp-v1: *kuka
sb3_jsrl/KukaGrasp-v2: *kuka
sb3_jsrl/KukaInstanceGrasp-v2: *kuka
