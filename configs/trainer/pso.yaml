# PSO of the six motor-pattern parameters [T_a1, T_a2, A_a, T_h1, T_h2, A_h] (paper Sec. III-B/C, V-A).
name: pso
n_particles: 20            # swarm size = robots of the batched env
iterations: 200
# Inertia omega of Eq. (2): global search, then local search from switch_iteration on (Sec. V-A).
switch_iteration: 160
w_global: 0.9
w_local: 0.4
c1: 1.49445                # acceleration constants of Eq. (2)
c2: 1.49445
vmax_fraction: 0.5         # |v_d| <= vmax_fraction * (upper_d - lower_d)
bound_handling: reflect    # reflect | clamp
# Fitness F = k1 f1 - k2 f2 - k3 f3 - k4 f4 (Eq. 5): walking steps, sum |dXcom| per step,
# mean (V_ref - V)^2 in cyclic walking, mean Lock Hip torque (N m). The paper gives no values.
k1: 1.0
k2: 1.0
k3: 50.0                   # the speed term must outweigh the ΔXcom a slower gait saves
k4: 0.02
k5: 0.0                    # effort term, not in the paper (0 = Eq. (5)): - k5 * |torque| of the sagittal
                           #   hips and ankles accumulated per walking step (~2,200 N m at 25 ms samples,
                           #   Table I's torque columns); f4 hardly depends on the motor patterns
k6: 0.0                    # mean-speed term, not in the paper (0 = Eq. (5)): - k6 * (V_ref - mean V)^2 in cyclic
                           #   walking, Table I's velocity deviation; f3 is mostly the speed's swing in each step
k7: 0.0                    # gait term, not in the paper (0 = Eq. (5)): - k7 * evaluation.walk_violation of the
                           #   episode (how far its gait report is outside WALK_BOUNDS), so the walk stays a walk
v_ref: 1.2                 # m/s (Sec. VI-A)
bounds:                    # search space, Eq. (4): [lower, upper]
  T_a1: [0.0, 0.6]
  T_a2: [0.6, 0.9]
  A_a: [0.0, 1.0]
  T_h1: [0.0, 0.4]
  T_h2: [0.4, 0.7]
  A_h: [0.0, 1.0]
steps: 30                  # walking steps that end an episode as a success (or a fall ends it)
episodes_per_particle: 2   # episodes (noise seeds) averaged per particle; 1 = the paper's single test, with
                           #   which a lucky episode of a fragile particle leads the swarm
reevaluate_best: 0         # further episodes of the global best per iteration, averaged into its fitness
                           #   (0 = the paper; >0 keeps one lucky episode from leading the swarm)
final_validation: 0        # at the end, V more runs of every personal best and of the global best; the
                           #   preset gets the best mean (0: the global best, as the paper)
time_limit: 20.0           # s, safety net for a robot that neither falls nor walks
base_controller: hand_tuned   # preset name (b4lc_torch/presets/<name>.yaml) or a .yaml path
export_preset: null        # also write the result here, e.g. b4lc_torch/presets/optimized.yaml (used by trainer=emrl)
num_threads: null          # env stepping threads (null: all cores, shared out among the workers)
workers: 2                 # processes the robots are split over (1: this process); 2 on 2 cores:
                           #   one's control step overlaps the other's physics, ~20 % faster
backend: local             # local: the workers are processes here; ray: Ray actors (one CPU each) of a
                           #   local Ray or of the cluster at ray.address (see README, Run it on a cluster)
