# @package _global_
# The recipe of checkpoints/cfv_rough_quick.pt: EM-RL of a two-output CFV (ankle torque, swing
# foot placement) on 10 cm ground under the walk of quick short steps, in one process.
#   python scripts/train.py experiment=emrl_quick10cm
defaults:
  - override /trainer: emrl

seed: 0
run_dir: outputs/emrl_quick10cm/seed${seed}
trainer:
  base_controller: hand_tuned_quick  # the walk of quick short steps
  max_height: 0.10              # m, structures of the training ground
  episodes: 240                 # explorations in all: 30 updates
  K: 8                          # explorations per update, run side by side
  terrains: 2                   # terrains per exploration, returns averaged
  common_terrain: true          # the K explorations share terrains; returns relative to their mean there
  memory_updates: 4             # sigma of Eq. (13) among the episodes of the last 4 updates
  num_best: 10                  # sigma: the best 10 of those 64 returns
  placement_scale: 0.004        # rad per unit of the second output (swing foot-placement angle)
  max_placement: 0.2            # rad clamp of that offset
  eval_every: 10                # mean-policy evaluation every 10 updates
  eval_episodes: 8              # robots per evaluation
  plot_group: 8                 # Fig. 7: episodes per point
  workers: 1                    # one process
  num_threads: 1                # one env stepping thread
