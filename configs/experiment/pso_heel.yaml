# @package _global_
# The recipe of b4lc_torch/presets/optimized.yaml: PSO of the heel-strike walk hand_tuned with the
# effort and mean-speed terms beyond Eq. (5), two episodes per particle and a final validation.
#   python scripts/train.py experiment=pso_heel trainer.export_preset=b4lc_torch/presets/optimized.yaml
defaults:
  - override /trainer: pso

seed: 0
run_dir: outputs/pso_heel/seed${seed}
trainer:
  k2: 15                        # weight of sum |dXcom| per step
  k3: 500                       # weight of the speed term (V_ref - V)^2
  k5: 0.02                      # effort: |sagittal hip + ankle torque| per walking step
  k6: 5000                      # mean speed: (V_ref - mean V)^2 in cyclic walking
  steps: 20                     # walking steps that end an episode as a success
  time_limit: 14                # s, safety net
  episodes_per_particle: 2      # noise seeds averaged per particle
  final_validation: 10          # 10 more runs of every personal best; the preset gets the best mean
  workers: 1                    # one process
  num_threads: 1                # one env stepping thread
