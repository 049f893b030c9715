# @package _global_
# pso_heel with the paper's single test per particle and no final validation, in two processes.
#   python scripts/train.py experiment=pso_heel_paper
defaults:
  - pso_heel

run_dir: outputs/pso_heel_paper/seed${seed}
trainer:
  episodes_per_particle: 1      # one episode per particle (Sec. V-A)
  final_validation: 0           # the preset gets the global best
  workers: 2                    # two processes
  num_threads: null             # the cores shared out
