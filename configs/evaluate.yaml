# scripts/evaluate.py: batched evaluation episodes of a B4LC controller (Table I metrics).
task: walk              # walk | rough
episodes: 10            # robots in one batched env; episode i is seeded seed + i
seed: 0
controller: hand_tuned  # preset name (configs/controller/*.yaml) or a path to a preset YAML
cfv: null               # pi | off; null: the preset's cfv.kind
max_height: 0.04        # m, terrain structures (rough only)
steps: 30               # success = this many walking steps without falling (the env's step_limit)
time_limit: 40.0        # s per episode
output: null            # JSON path for the per-episode rows and the summary

hydra:
  run:
    dir: outputs/evaluate/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/evaluate/multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
