# scripts/figures.py: Figs. 8-10 of the paper from batched rollouts of B4LC controller(s).
task: walk              # walk | rough
episodes: 4             # robots in one batched env; episode i is seeded seed + i
seed: 0
controller: hand_tuned  # preset name (b4lc_torch/presets/*.yaml) or a path to a preset YAML
compare: null           # optional second preset (e.g. optimized) drawn next to it in Fig. 8
cfv: null               # pi | off | <learned CFV checkpoint .pt>; null: the preset's cfv.kind
checkpoint: null        # learned CFV checkpoint (.pt); same as cfv=<path>
max_height: 0.04        # m, terrain structures (rough only)
steps: 30               # the env's step_limit (walking steps per episode)
time_limit: 20.0        # s per episode
robot: 0                # robot shown in Figs. 9 and 10
figs: [8, 9, 10]        # which figures to draw
compile: true           # torch.compile the controller
out_dir: outputs/figures # where fig8_gait_cycle.png, fig9_pelvis_height.png, fig10_xcom_correction.png go

hydra:
  run:
    dir: outputs/figures/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/figures/multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
