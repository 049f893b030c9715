# @package _global_
# PPO (stock TorchRL Collector, GAE, ClipPPOLoss) on the reflex of emrl_paper8cm: the same walk,
# ground, CFV network, clamp and random theta_0, and about its episode budget (150 episodes of
# ~12 s walking, ~480 CFV decisions each).
#   python scripts/train.py experiment=ppo_paper8cm seed=0
defaults:
  - override /trainer: ppo

seed: 0
run_dir: outputs/ppo_paper8cm/seed${seed}
trainer:
  base_controller: paper_optimized  # the motor patterns of the paper's PSO protocol, CFV off
  max_height: 0.08              # m, structures of the training ground
  frames: 73728                 # CFV decisions in all: 72 batches of 1024
  max_torque: 150.0             # N m: body weight on the foot's 0.21 m toe lever
  init_std: 15.0                # N m, theta_0 ~ N(0, 15^2), as emrl_paper8cm
  eval_every: 12                # mean-policy evaluation every 12 batches
  eval_episodes: 16             # robots per evaluation
  num_threads: 1                # one env stepping thread
