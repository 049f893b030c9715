# @package _global_
# The recipe of checkpoints/cfv_paper.pt: the paper's EM-RL protocol (one exploration per update,
# sigma of all episodes, the ankle-only CFV, the return of Eq. (11), random theta_0) on the
# paper-structured walk paper_optimized, on 8 cm ground; checkpoints/cfv_paper.pt is seed 2 of the
# training seeds 0-2 (the highest final mean-policy return of the three logs).
#   python scripts/train.py experiment=emrl_paper8cm seed=2
defaults:
  - override /trainer: emrl

seed: 0
run_dir: outputs/emrl_paper8cm/seed${seed}
trainer:
  base_controller: paper_optimized  # the motor patterns of the paper's PSO protocol, CFV off
  max_height: 0.08              # m, structures of the training ground
  episodes: 150                 # explorations = updates (K = 1)
  max_torque: 150.0             # N m: body weight on the foot's 0.21 m toe lever, the most plantar-flexion it can hold
  init_std: 15.0                # N m, theta_0 ~ N(0, 15^2): the exploration scale's size
  eval_every: 25                # mean-policy evaluation every 25 updates
  eval_episodes: 16             # robots per evaluation
  plot_group: 10                # Fig. 7: episodes per point
  workers: 1                    # one process
  num_threads: 1                # one env stepping thread
