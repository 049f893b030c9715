# scripts/render.py: a headless GIF/MP4 of one episode.
task: walk              # walk | rough | slope | steps
seed: 0
controller: hand_tuned  # preset name or path to a preset YAML
cfv: null               # pi | off | path to a learned CFV checkpoint; null: the preset's
checkpoint: null        # learned CFV checkpoint (.pt); same as cfv=<path>
max_height: 0.04        # m (rough only)
slope_deg: 5.0          # incline (deg, > 0 uphill; slope only)
step_height: -0.10      # m per step (> 0 up, < 0 down; steps only)
stairs: 1               # steps of step_height (steps only)
seconds: 10.0
fps: 25
width: 480
height: 360
camera: side            # side | back
output: outputs/walk.gif # .gif or .mp4
strip: null             # optional PNG path: 8 frames side by side
compile: true           # torch.compile the controller (the same numbers as evaluate.py)

hydra:
  run:
    dir: outputs/render/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
