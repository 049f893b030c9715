# scripts/evaluate.py: batched evaluation episodes of a B4LC controller, and the paper's Table I.
task: walk              # walk | rough | slope | steps
episodes: 10            # robots in one batched env; episode i is seeded seed + i
seed: 0
controller: hand_tuned  # preset name (b4lc_torch/presets/*.yaml) or a path to a preset YAML
cfv: null               # pi | off | <learned CFV checkpoint .pt>; null: on rough the shipped
                        # checkpoints/cfv_rough.pt (if present), else the preset's cfv.kind
checkpoint: null        # learned CFV checkpoint (.pt, e.g. an EM-RL run's checkpoint.pt); same as cfv=<path>
ablate: []              # motor patterns switched off in `controller` (not the baseline): leg_propel, active_hip_swing
baseline_cfv: null      # the baseline's CFV (pi | off | <.pt>); null: the same as the controller's
baseline: null          # Table I "before" row: this preset on the same seeds (null: no Table I)
max_height: 0.04        # m, terrain structures (rough only)
density: null           # structures per m² of rough ground (null: the task's default, 1.2)
slope_deg: 5.0          # incline (deg, > 0 uphill) after the flat start (slope only)
step_height: -0.10      # m per step (> 0 up, < 0 down), its edge 2.5-3.5 m ahead (steps only)
stairs: 1               # steps of step_height, 0.3 m treads (steps only; 1: a single step)
push_force: null        # [fx, fy, fz] N on the pelvis (world frame, x forward, y left); null: no push
push_time: 3.0          # s after each robot's cyclic walking starts (its first heel strike)
push_duration: 0.2      # s
steps: 30               # success = this many walking steps without falling (the env's step_limit)
time_limit: 40.0        # s per episode
compile: true           # torch.compile the controller (about 30 s once, then ~20x faster control steps)
output: null            # JSON path for the per-episode rows, the summary and Table I (+ a .csv of Table I)
workers: 1              # processes / Ray actors the episodes are split over (1 with backend=local: this process)
backend: local          # local: worker processes here; ray: Ray actors (one CPU each); robot i keeps seed + i either way
ray:
  address: null         # backend=ray: null starts a local Ray; auto joins the cluster this machine is a node of

hydra:
  run:
    dir: outputs/evaluate/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/evaluate/multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
