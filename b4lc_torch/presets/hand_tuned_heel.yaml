# B4LC, heel-strike walk: all eight human-walk bounds of evaluation.WALK_BOUNDS on flat ground,
# CFV off (seeds 0-29 / 100-129: 30/30 and 30/30 at 1.24 / 1.25 m/s, step 0.465 / 0.463 s of
# 0.55 / 0.56 m, peak foot force 1.48 / 1.47 body weights, double support 0.26, stance 0.63,
# stance knee 0.49 rad, swing knee 1.21 rad, 2026-12-17). The swing foot is held toe up
# (ankle.swing_foot_pitch -0.21: heel first), the landing gate is later (phases.min_swing 0.26 s)
# and the stance ankle has per-phase references and a double-support hand-over
# (docs/experiments.md, "Per-phase stance-ankle references"). Leg Propel off: 30/30 at 0.92 m/s
# (-25 %); Active Hip Swing off: 0/30. Not yet the base of optimized, the EM-RL CFV or the figures
# (they use hand_tuned). Searched from hand_tuned (21 values, unrounded, 23 min on 2 cores):
#   python scripts/tune_reflexes.py --preset hand_tuned --particles 24 --seeds 3 --seconds 12
#     --iterations 30 --seed 31 --cfv off --gait-weight 6 --range ankle.swing_foot_pitch=-0.5:0
#     phases.min_swing=0.2:0.32 phases.min_double_support=0:0.1 ankle.stance_angle=-0.2:0.05
#     ankle.propel_angle=-0.05:0.3 ankle.kp_propel=50:250 foot_placement.theta0=0.05:0.3
#     foot_placement.c_v=0.15:0.4 foot_placement.retraction=0:10 foot_placement.kp_swing=100:250
#     knee.extend_after=0.1:0.3 knee.landing_angle=0:0.2 knee.acceptance_angle=0.1:0.3
#     knee.kp_stance=250:500 knee.propel_angle=0.3:0.9 knee.kp_propel=30:400
#     phases.propel_angle=0.1:0.3 phases.max_propulsion=0.1:0.3 motor_patterns.params.2=0.3:0.8
#     motor_patterns.params.5=0.1:0.3 posture.pitch_ref=0:0.15 --output hand_tuned_heel.yaml
# Units: s, rad, N, N m, m/s.
control_timestep: 0.002
v_ref: 1.2
contact_force: 60.0
modes:
  standing_time: 0.3
  shift_time: 0.6
  first_swing_leg: right
phases:
  propel_angle: 0.22616027433502564
  max_propulsion: 0.19287567353510848
  min_swing: 0.26185709353410963
  lock_margin: 0.05
  landing_offset: -0.2
  max_swing: 0.6
  min_double_support: 0.046170364495973316
motor_patterns:
  params:
  - 0.3
  - 0.7
  - 0.4590311550143913
  - 0.2242
  - 0.4641
  - 0.18640605065778434
  lp_duration: 0.25
  ahs_duration: 0.35
  lp_max_torque: 200.0
  ahs_max_torque: 300.0
posture:
  pitch_ref: 0.06474682036337251
  kp_pitch: 901.3
  kd_pitch: 100.0
  kp_roll: 1500.0
  kd_roll: 150.0
  kp_yaw: 667.0
  kd_yaw: 15.7
foot_placement:
  theta0: 0.20939717338061992
  start_theta0: 0.2
  ramp_time: 2.0
  c_d: -0.0335
  c_v: 0.23028942005358247
  kp: 254.1
  kd: 54.19
  retraction: 8.103452584723502
  max_angle: 0.6
  clearance_angle: 0.0
  kp_swing: 147.02732856580965
  kd_swing: 16.4
  lat_offset: 0.0253
  lat_c_v: 0.0
  kp_lat: 277.0
  kd_lat: 30.7
  kp_yaw: 109.4
  kd_yaw: 15.0
knee:
  acceptance_angle: 0.10663631170975427
  stance_angle: 0.0142
  kp_stance: 275.2388804582544
  kd_stance: 33.21
  propel_angle: 0.5346549269072656
  kp_propel: 49.32891374771286
  swing_angle: 1.179
  kp_swing: 116.6
  kd_swing: 8.0
  extend_after: 0.23064495267031979
  extend_ramp: 0.1777
  landing_angle: 0.10762951114150823
  kp_extend: 194.9
  kd_extend: 20.0
  c_ground: 3.0
ankle:
  swing_foot_pitch: -0.2087689494588869
  kp_swing: 80.0
  kd_swing: 4.0
  kp_stance: 135.7
  kd_stance: 20.0
  kp_roll: 40.0
  kd_roll: 2.0
  standing_gain: 1100.0
  lateral_gain: 3000.0
  standing_offset: -0.05
  initiation_lean: 0.08
  weight_shift: 0.3
  initiation_torque: -60.0
  stance_angle: -0.0749989283339276
  propel_angle: 0.12464490957974671
  kp_propel: 159.50898800848518
cfv:
  kind: 'off'
  kp: 83.4
  ki: 88.5
  max_torque: 60.0
  update_period: 0.025
xcom:
  step_duration: 0.45
holds:
  posture:
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.1
  - -0.3
  - 0.0
  - -0.1
  - -0.3
  kp_abdomen: 400.0
  kd_abdomen: 40.0
  kp_arm: 40.0
  kd_arm: 4.0
