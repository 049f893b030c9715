# PPO of the learned CFV reflexes a ~ N(theta^T Phi(s), sigma^2) with stock TorchRL parts
# (Collector over the reflex env, GAE, ClipPPOLoss), beside EM-RL (emrl.yaml) on the same problem:
#   .venv/bin/python scripts/train.py trainer=ppo seed=0
# The mean policy is the learned CFV: scripts/evaluate.py checkpoint=outputs/ppo/seed0/checkpoint.pt
name: ppo
frames: 51200              # total CFV decisions (25 ms env steps) of the run
frames_per_batch: 1024     # decisions per collected batch (num_envs robots x 128 decisions)
num_envs: 8                # robots of the reflex env, stepped side by side
epochs: 4                  # passes over each batch
minibatch: 256             # decisions per gradient step
actor_lr: 0.05             # Adam step size of theta (N m) and of sigma's parameter
critic_lr: 0.001           # Adam step size of the critic
gamma: 0.95                # discount per decision (horizon ~20 decisions, 0.5 s: about one walking step)
lmbda: 0.95                # GAE lambda
clip_epsilon: 0.2          # PPO ratio clip
entropy_coeff: 0.0         # entropy bonus (sigma is bounded by sigma_min / sigma_max instead)
critic_coeff: 1.0          # weight of the critic loss
max_grad_norm: 1.0         # gradient clip (all parameters together)
sigma_init: 5.0            # N m, exploration std of each ankle torque at the start
sigma_min: 1.0             # N m, bounds of the learned sigma (sigma_min = sigma_max: a fixed sigma)
sigma_max: 15.0
critic_cells: [64, 64]     # hidden layers of the critic MLP over the two legs' CFV states
reward_gain: 3.0           # k of Eq. (14): r = exp(-k |dXcom|), 1/m (as emrl.yaml)
rbf:                       # RBF grid over s = [x1 CoM-foot (m), x2 CoM velocity (m/s), x3 stance progress]
  centers_per_dim: [2, 5, 2]  # as emrl.yaml: 20 features
  low: [-0.3, 0.0, 0.0]
  high: [0.3, 2.0, 1.0]
  width_factor: 1.0
output_scale: 1.0          # N m per unit of theta^T Phi
max_torque: 60.0           # N m: clamp of the mean CFV torque and bound of the env's action
init_std: 2.0              # theta_0 ~ N(0, init_std^2), as emrl.yaml
max_height: 0.06           # m, training ground (as emrl.yaml)
density: 1.2               # structures per m² of the training ground
steps: 30                  # walking steps that end an episode (or a fall)
time_limit: 25.0           # s, safety net
base_controller: optimized # falls back to hand_tuned (log line) while b4lc_torch/presets/optimized.yaml is missing
eval_every: 5              # evaluate the mean policy before the first batch and every N batches (0: never)
eval_episodes: 8           # robots per evaluation
plot_group: null           # figure: episodes per point (null: one point per batch)
num_threads: null          # env stepping threads (null: all cores)
