# Training entry point: `python scripts/train.py [trainer=pso|emrl|ppo] [experiment=<name>] [key=value ...]`.
# PSO of the motor patterns (Sec. III-B/C, V-A, Fig. 6), then EM-RL of the CFV reflexes (Sec. IV, V-B, Fig. 7).
# The trainer defaults are the paper's protocol; experiment=<name> (configs/experiment/<name>.yaml)
# sets the recipe of a shipped artefact on top of them; the run records its name (config.experiment).
defaults:
  - trainer: pso
  - _self_
  - optional experiment: null       # after _self_: an overlay's keys win over the ones below

seed: 0                                   # run seed: PSO swarm / EM-RL exploration, env seeds per iteration
run_dir: outputs/${trainer.name}/seed${seed}   # CSV logs, checkpoint.pt, figures, optimized.yaml (relative to the cwd)
resume: false                             # continue from <run_dir>/checkpoint.pt (bit-exact with an uninterrupted run)
overwrite: false                          # allow starting over in a run_dir that already holds a checkpoint
logger: auto                              # TorchRL logger mirror: auto (tensorboard if importable, else csv) | tensorboard | csv | none
progress: true                            # tqdm progress bar
compile: true                             # torch.compile the controller (~20x faster control steps, ~30 s to compile)
ray:                                      # trainer.backend=ray (PSO, EM-RL): where the Ray actors run
  address: null                           # null: start a local Ray on this machine; auto: join the cluster this
                                          #   machine is a node of (ray start --head / --address=...); or <head ip>:6379

hydra:
  run:
    dir: ${run_dir}                       # Hydra's .hydra/ and train.log go into the run folder
  job:
    chdir: false
