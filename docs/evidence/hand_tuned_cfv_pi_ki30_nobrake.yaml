# hand_tuned with the PI CFV reflex on (cfv.kind pi), cfv.ki 30 (from 88.5) and no plantar-flexion (cfv.max_brake 0): a reflex that only speeds a slow body up (docs/results/pushes_and_slopes.md, "The PI CFV reflex against pushes")
# Units: s, rad, N, N m, m/s.
control_timestep: 0.002      # s; must equal the env's control_timestep
v_ref: 1.2                   # m/s, reference walking speed (paper Section VI-A)
contact_force: 60.0          # N under heel + toe that counts as ground contact

modes:
  standing_time: 0.3         # s of quiet standing before walking initiation
  shift_time: 0.6            # s of weight shift onto the stance leg before the first step
  first_swing_leg: right

phases:
  propel_angle: 0.22616027433502564 # rad thigh angle behind the body that starts propulsion
  max_propulsion: 0.19287567353510848 # s; propulsion ends by then if the other leg supports
  min_swing: 0.26185709353410963 # s before a swing leg may strike the ground
  lock_margin: 0.05          # rad before the swing target at which heel strike (Lock Hip) begins
  landing_offset: -0.2       # m; contact lands the foot unless it is further than this behind the CoM (see phases.py)
  max_swing: 0.6             # s; ... or after this long in the air (no endless wait on a foot behind the body)
  min_double_support: 0.046170364495973316 # s the other leg must have supported the body before a propelling leg lifts off

motor_patterns:
  # [T_a1, T_a2, A_a, T_h1, T_h2, A_h]: Leg Propel (ankle) and Active Hip Swing (hip).
  # T1, T2 are fractions of the constant T3; A is a fraction of max_torque (bounds: Eq. (4)).
  params: [0.3, 0.7, 0.4590311550143913, 0.2242, 0.4641, 0.18640605065778434]
  lp_duration: 0.25          # T3 of Leg Propel, s
  ahs_duration: 0.35         # T3 of Active Hip Swing, s
  lp_max_torque: 200.0       # N m (the ankle_y limit)
  ahs_max_torque: 300.0      # N m (the hip_y limit)

posture:                     # trunk pitch / roll / yaw through the supporting hip(s)
  pitch_ref: 0.06474682036337251
  kp_pitch: 901.3
  kd_pitch: 100.0
  kp_roll: 1500.0
  kd_roll: 150.0
  kp_yaw: 667.0
  kd_yaw: 15.7

foot_placement:              # swing leg: theta = theta0 + c_d d + c_v v (sagittal); XcoM-based (lateral)
  theta0: 0.20939717338061992 # cyclic walking ...
  start_theta0: 0.2          # ... reached from this value (initiation, first steps)
  ramp_time: 2.0             # s of cyclic walking
  c_d: -0.0335
  c_v: 0.23028942005358247
  kp: 254.1                  # Lock Hip gains
  kd: 54.19
  retraction: 8.103452584723502 # rad/s the Lock Hip target moves back in heel strike (late-swing leg retraction)
  max_angle: 0.6             # rad, theta at most this: after a forward push the foot still reaches the ground
                             #   (never reached walking unpushed on flat ground; push recovery, docs/experiments/pushes_and_slopes.md)
  clearance_angle: 0.0       # rad thigh flexion the swing leg reaches at least (0: off)
  kp_swing: 147.02732856580965 # soft guidance towards the target while Active Hip Swing drives
  kd_swing: 16.4
  lat_offset: 0.0253         # m; lateral placement: swing foot at XcoM + side * lat_offset
  lat_c_v: 0.0               # extra lateral velocity gain (m per m/s) beyond the XcoM's 1/w0
  kp_lat: 277.0              # N m per m of lateral foot error
  kd_lat: 30.7
  kp_yaw: 109.4
  kd_yaw: 15.0

knee:
  acceptance_angle: 0.10663631170975427 # knee yields a little in weight acceptance
  stance_angle: 0.0142       # knee locking in stabilization
  kp_stance: 275.2388804582544
  kd_stance: 33.21
  propel_angle: 0.5346549269072656
  kp_propel: 49.32891374771286
  swing_angle: 1.179         # flexion for foot clearance, then extension before landing
  kp_swing: 116.6
  kd_swing: 8.0
  extend_after: 0.23064495267031979 # s after lift-off the knee starts extending ...
  extend_ramp: 0.1777        # ... over this time, to
  landing_angle: 0.10762951114150823 # (knee extension reflex before landing)
  kp_extend: 194.9
  kd_extend: 20.0
  c_ground: 3.0              # rad more swing flexion per rad of incline, up or down (foot clearance on slopes)

ankle:
  swing_foot_pitch: -0.2087689494588869 # rad world foot pitch in swing (> 0 toe down, < 0 toe up: this foot lands heel first)
  kp_swing: 80.0
  kd_swing: 4.0
  kp_stance: 135.7           # stance ankle stiffness: the CoP rolls heel to toe
  kd_stance: 20.0
  stance_angle: -0.0749989283339276 # rad stabilization reference (< 0 dorsi-flexed: the shank leans forward over the foot)
  propel_angle: 0.12464490957974671 # rad propulsion reference (> 0 plantar-flexed: the spring pushes with Leg Propel) ...
  kp_propel: 159.50898800848518 # ... and its stiffness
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
  kind: "pi"                 # pi | off | path to a learned CFV checkpoint
  kp: 83.4
  ki: 30.0
  max_torque: 60.0
  max_brake: 0.0             # N m of plantar-flexion at most (the reflex never brakes)
  update_period: 0.025       # s; a new CFV action every 25 ms, held in between (paper IV-C)

xcom:
  step_duration: 0.45        # s, the ΔXcom reference's stance: evaluate.py's measured "contact" per step (0.452 s)

holds:                       # passive joints: abdomen z/y/x, then per arm shoulder_y/x, elbow
  posture: [0.0, 0.0, 0.0, 0.0, 0.1, -0.3, 0.0, -0.1, -0.3]
  kp_abdomen: 400.0
  kd_abdomen: 40.0
  kp_arm: 40.0
  kd_arm: 4.0
