# Training entry point: `python scripts/train.py [trainer=pso|emrl|ppo] [experiment=<name>] [key=value ...]`.
# PSO of the motor patterns (Sec. III-B/C, V-A, Fig. 6), then EM-RL of the CFV reflexes (Sec. IV, V-B, Fig. 7).
# The trainer defaults are the paper's protocol; experiment=<name> (configs/experiment/<name>.yaml)
# sets the recipe of a shipped artefact on top of them; the run records its name (config.experiment).
defaults:
  - train_schema                    # b4lc_torch/trainers/settings.py: RunSettings, every run key and its meaning
  - trainer: pso
  - _self_
  - optional experiment: null       # after _self_: an overlay's keys win over the ones below

run_dir: outputs/${trainer.name}/seed${seed}
compile: true                       # scripts compile the controller (~30 s once, then ~20x faster control steps)

hydra:
  run:
    dir: ${run_dir}                       # Hydra's .hydra/ and train.log go into the run folder
  job:
    chdir: false
