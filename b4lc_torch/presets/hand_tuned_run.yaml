# B4LC, hand-tuned run: an earlier base gait kept for comparison with the walk hand_tuned.yaml,
# a stiff-legged slow run with a flight phase. Motor patterns set by hand; reflex gains refined by a
# batched PSO search within ±40 % of hand-set values, CFV off:
#   python scripts/tune_reflexes.py --preset <this, before> --cfv off --particles 16 --seeds 2
#     --seconds 12 --iterations 30
# Its gait: docs/results/gait.md. Sign conventions are those of suites/biped.xml (hip_y > 0
# extension, ankle_y > 0 plantar-flexion). Units: s, rad, N, N m, m/s.
control_timestep: 0.002      # s; must equal the env's control_timestep
v_ref: 1.2                   # m/s, reference walking speed (paper Section VI-A)
contact_force: 60.0          # N under heel + toe that counts as ground contact

modes:
  standing_time: 0.3         # s of quiet standing before walking initiation
  shift_time: 0.6            # s of weight shift onto the stance leg before the first step
  first_swing_leg: right

phases:
  propel_angle: 0.25         # rad thigh angle behind the body that starts propulsion
  max_propulsion: 0.25       # s; propulsion ends by then if the other leg supports
  min_swing: 0.15            # s before a swing leg may strike the ground
  lock_margin: 0.05          # rad before the swing target at which heel strike (Lock Hip) begins
  landing_offset: -0.2       # m; contact lands the foot unless it is further than this behind the CoM (see phases.py)
  max_swing: 0.6             # s; ... or after this long in the air (no endless wait on a foot behind the body)

motor_patterns:
  # [T_a1, T_a2, A_a, T_h1, T_h2, A_h]: Leg Propel (ankle) and Active Hip Swing (hip).
  # T1, T2 are fractions of the constant T3; A is a fraction of max_torque (bounds: Eq. (4)).
  params: [0.3, 0.7, 0.5, 0.2, 0.7, 0.2]
  lp_duration: 0.25          # T3 of Leg Propel, s
  ahs_duration: 0.35         # T3 of Active Hip Swing, s
  lp_max_torque: 200.0       # N m (the ankle_y limit)
  ahs_max_torque: 300.0      # N m (the hip_y limit)

posture:                     # trunk pitch / roll / yaw through the supporting hip(s)
  pitch_ref: 0.0573
  kp_pitch: 958.1
  kd_pitch: 100.0
  kp_roll: 1500.0
  kd_roll: 150.0
  kp_yaw: 357.4
  kd_yaw: 18.3

foot_placement:              # swing leg: theta = theta0 + c_d d + c_v v (sagittal); XcoM-based (lateral)
  theta0: 0.102              # cyclic walking ...
  start_theta0: 0.2          # ... reached from this value (initiation, first steps)
  ramp_time: 2.0             # s of cyclic walking
  c_d: -0.0302
  c_v: 0.224
  kp: 221.0                  # Lock Hip gains
  kd: 34.7
  clearance_angle: 0.0       # rad thigh flexion the swing leg reaches at least (0: off)
  kp_swing: 83.3             # soft guidance towards the target while Active Hip Swing drives
  kd_swing: 19.3
  lat_offset: 0.0628         # m; lateral placement: swing foot at XcoM + side * lat_offset
  lat_c_v: 0.0               # extra lateral velocity gain (m per m/s) beyond the XcoM's 1/w0
  kp_lat: 324.6              # N m per m of lateral foot error
  kd_lat: 39.0
  kp_yaw: 106.2
  kd_yaw: 10.8

knee:
  acceptance_angle: 0.147    # knee yields a little in weight acceptance
  stance_angle: 0.08         # knee locking in stabilization
  kp_stance: 640.0
  kd_stance: 40.0
  propel_angle: 0.40
  kp_propel: 80.0
  swing_angle: 1.16          # flexion for foot clearance, then extension before landing
  kp_swing: 139.6
  kd_swing: 8.0
  extend_after: 0.25         # s after lift-off the knee starts extending ...
  extend_ramp: 0.12          # ... over this time, to
  landing_angle: 0.05        # (knee extension reflex before landing)
  kp_extend: 234.9
  kd_extend: 20.0

ankle:
  swing_foot_pitch: -0.0488  # rad world foot pitch in swing (< 0 toe up, for a heel strike)
  kp_swing: 80.0
  kd_swing: 4.0
  kp_stance: 251.8           # stance ankle stiffness: the CoP rolls heel to toe
  kd_stance: 20.0
  kp_roll: 40.0
  kd_roll: 2.0
  # Both feet on the ground (standing, weight shift): ankle strategy on the XcoM.
  standing_gain: 1100.0      # N m per m of XcoM ahead of its target (sagittal)
  lateral_gain: 3000.0       # N m per m of XcoM beside its target (frontal)
  standing_offset: -0.05     # m, XcoM target relative to the sole centres (above the ankles)
  initiation_lean: 0.08      # m further forward during walking initiation
  weight_shift: 0.3          # fraction of the way from mid-feet to the stance foot
  initiation_torque: -60.0   # N m dorsi-flexion shared by the feet on the ground in walking initiation

cfv:
  kind: "off"                # pi | off | path to a learned CFV checkpoint
  kp: 72.0
  ki: 69.6
  max_torque: 60.0
  update_period: 0.025       # s; a new CFV action every 25 ms, held in between (paper IV-C)

xcom:
  step_duration: 0.21        # s, the ΔXcom reference's stance: evaluate.py's measured "contact" per step (0.213 s)

holds:                       # passive joints: abdomen z/y/x, then per arm shoulder_y/x, elbow
  posture: [0.0, 0.0, 0.0, 0.0, 0.1, -0.3, 0.0, -0.1, -0.3]
  kp_abdomen: 400.0
  kd_abdomen: 40.0
  kp_arm: 40.0
  kd_arm: 4.0
