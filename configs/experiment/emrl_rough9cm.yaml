# @package _global_
# The recipe of checkpoints/cfv_rough.pt: EM-RL of a three-output CFV (ankle torque, swing foot
# placement, swing knee clearance) on 9 cm ground under the walk hand_tuned, in one process.
#   python scripts/train.py experiment=emrl_rough9cm
defaults:
  - override /trainer: emrl

seed: 0
run_dir: outputs/emrl_rough9cm/seed${seed}
trainer:
  base_controller: hand_tuned   # the heel-strike walk the reflex is learned on
  max_height: 0.09              # m, structures of the training ground
  episodes: 240                 # explorations in all: 30 updates
  K: 8                          # explorations per update, run side by side
  terrains: 2                   # terrains per exploration, returns averaged
  common_terrain: true          # the K explorations share terrains; returns relative to their mean there
  memory_updates: 4             # sigma of Eq. (13) among the episodes of the last 4 updates
  num_best: 20                  # sigma: the best 20 of those 64 returns
  return_per: step              # the mean reward times the walking steps, not Eq. (11)'s sum over time
  placement_scale: 0.004        # rad per unit of the second output (swing foot-placement angle)
  max_placement: 0.2            # rad clamp of that offset
  clearance_scale: 0.06         # rad per unit of the third output (extra swing knee flexion)
  max_clearance: 0.5            # rad clamp of that extra flexion
  eval_every: 3                 # mean-policy evaluation every 3 updates
  eval_episodes: 16             # robots per evaluation
  plot_group: 8                 # Fig. 7: episodes per point
  workers: 1                    # one process
  num_threads: 1                # one env stepping thread
