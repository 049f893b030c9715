# @package _global_
# The recipe of b4lc_torch/presets/paper_optimized.yaml: the paper's PSO protocol (trainer=pso:
# Eq. (5)-(9), one test per particle, CFV off, flat ground) on the paper-structured walk `paper`.
#   python scripts/train.py experiment=pso_paper trainer.export_preset=b4lc_torch/presets/paper_optimized.yaml
defaults:
  - override /trainer: pso

seed: 0
run_dir: outputs/pso_paper/seed${seed}
trainer:
  base_controller: paper        # the walk without sagittal foot-placement feedback
  workers: 1                    # one process
  num_threads: 1                # one env stepping thread
