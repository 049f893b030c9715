# @package _global_
# The recipe of docs/pso_gait_term_result.yaml: pso_heel held inside the walk bounds by the gait
# term, with a stronger effort term, in two processes.
#   python scripts/train.py experiment=pso_heel_gait
defaults:
  - pso_heel

run_dir: outputs/pso_heel_k100/seed${seed}
trainer:
  k5: 0.05                      # effort: |sagittal hip + ankle torque| per walking step
  k7: 100                       # gait: the episode's walk_violation (outside evaluation.WALK_BOUNDS)
  workers: 2                    # two processes
  num_threads: null             # the cores shared out
