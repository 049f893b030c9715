# EM-RL of the learned CFV reflexes a = theta^T Phi(s) on rough ground (paper Sec. IV, V-B).
# The shipped reflex (checkpoints/cfv_rough.pt, on the walk `hand_tuned`, 9 cm ground, ankle torque,
# swing foot placement and swing knee clearance, the return counted per walking step) is these
# defaults in one process: .venv/bin/python scripts/train.py trainer=emrl seed=0 trainer.workers=1
#   trainer.num_threads=1 (README, Rough ground, for what it
# changes). The paper's ankle-only CFV and return: trainer.placement_scale=null trainer.clearance_scale=null
#   trainer.return_per=time.
# The paper's protocol, for comparison: trainer.K=1 trainer.terrains=1 trainer.common_terrain=false
#   trainer.memory_updates=null trainer.num_best=10 (one episode per update, best sigma of all), and for the paper's
#   task and reflex trainer.max_height=0.04 with the ankle-only CFV and return above.
name: emrl
episodes: 240              # total episodes = explorations (updates = episodes / K); 480 (seed 0) walked fewer
                           #   10 cm test seeds than its own 240-episode checkpoint (docs/experiments/emrl_cfv.md)
K: 8                       # exploratory episodes per update, run side by side (K=1: the paper's protocol)
num_best: 20               # sigma of Eq. (13): best episodes used by the update (of the 32 in memory_updates' window);
                           #   with 10 they are all walking ones, ranked by Eq. (14) alone, which pays less
                           #   swing clearance; with 20 the falls count (docs/experiments/emrl_heel_strike.md)
explore_scale: 15.0        # std of the parameter-space exploration theta_k = theta + eps (theta in N m)
decay: 0.99                # exploration scale *= decay after every update
min_scale: 2.0             # floor of the exploration scale
max_episodes: null         # cap of the episode memory (null: keep all; lowest returns are evicted)
memory_updates: 4          # sigma's window: best episodes of the last N updates only (null: of all, Eq. (13));
                           #   with noisy returns the all-time best are lucky ones that freeze theta
reward_gain: 3.0           # k of Eq. (14): r = exp(-k |dXcom|), 1/m (the paper gives no value)
return_per: step           # step: beyond the paper, the mean r times the walking steps (a faster gait is
                           #   not paid less for its 30 steps) | time: Eq. (11), the sum of r over the 25 ms samples
rbf:                       # RBF grid over s = [x1 CoM-foot (m), x2 CoM velocity (m/s), x3 stance progress]
  centers_per_dim: [2, 5, 2]  # 20 features: 5 along the speed, whose error CFV corrects
  low: [-0.3, 0.0, 0.0]
  high: [0.3, 2.0, 1.0]
  width_factor: 1.0
output_scale: 1.0          # N m per unit of theta^T Phi
max_torque: 60.0           # N m clamp of the CFV torque (null: none)
placement_scale: 0.004     # beyond the paper: rad per unit of a second output theta_p^T Phi, added to the swing
                           #   leg's foot-placement angle theta0 (forward > 0), so an exploration of 15 moves
                           #   the step by 0.06 rad; null: the paper's ankle-only CFV
max_placement: 0.2         # rad clamp of that offset (with max_torque set)
clearance_scale: 0.06      # beyond the paper: rad per unit of a third output theta_c^T Phi (needs placement_scale),
                           #   added to the swing knee's flexion target knee.swing_angle (foot clearance);
                           #   null: no third output
max_clearance: 0.5         # rad clamp of that extra flexion (with max_torque set)
hip_clearance_scale: null  # beyond the paper: rad per unit of a fourth output theta_h^T Phi (needs clearance_scale),
                           #   added to the swing thigh's least flexion foot_placement.clearance_angle; null: none
max_hip_clearance: null    # rad clamp of that extra thigh flexion, to be set with hip_clearance_scale when max_torque
                           #   is set (the measured runs: 0.4); null here, so that runs started before it resume
init_std: 2.0              # theta_0 ~ N(0, init_std^2) ("initialized randomly", Sec. V-B)
max_height: 0.09           # m, training ground: hand_tuned with CFV off walks 90 % of 4 cm, 66 % of 7 cm and 43 %
                           #   of 9 cm ground; learned here the reflex walks more of 7 cm ground too than one
                           #   learned on 7 cm: on 9 cm more explorations fall, so survival ranks (docs/experiments/emrl_heel_strike.md)
density: 1.2               # structures per m² of the training ground (the rough task's default)
steps: 30                  # walking steps that end an episode (or a fall)
time_limit: 25.0           # s, safety net
base_controller: hand_tuned # preset name or .yaml path; optimized falls back to hand_tuned (log line) while
                           #   b4lc_torch/presets/optimized.yaml is missing
eval_every: 3              # evaluate the mean policy before the first update and every N updates (0: never)
eval_episodes: 16          # robots per evaluation, the same terrains every time
plot_group: 8              # Fig. 7: episodes per point (null: one point per update; with K=1 try 10)
num_threads: null          # env stepping threads (null: all cores, shared out among the workers)
workers: 2                 # processes the robots are split over (1: this process); 2 on 2 cores:
                           #   one's control step overlaps the other's physics, ~20 % faster
backend: local             # local: the workers are processes here; ray: Ray actors (one CPU each) of a
                           #   local Ray or of the cluster at ray.address (see README, Run it on a cluster)
terrains: 2                # episodes (terrains) per exploration theta_k, returns averaged (1: the paper)
common_terrain: true       # true: the K episodes of an update share their terrains, returns taken
                           #   relative to a reference on them (the paper: false, raw returns)
relative_to: explorations  # that reference: mean_policy (one more run of theta_e per terrain) |
                           #   explorations (the mean return of the K explorations on that terrain)
converge_tol: null         # stop once theta moved less than this (max-norm) in each of the last
converge_patience: 20      #   converge_patience updates (Algorithm 1's theta_{e+1} = theta_e); null: never
