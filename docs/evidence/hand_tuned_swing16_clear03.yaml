# hand_tuned with knee.swing_angle 1.6 and foot_placement.clearance_angle 0.3 (swing knee and thigh clearance): a fixed change tested on 9 cm ground; on flat ground it runs (1.66 m/s, 4 % flight; docs/experiments/rough_ground_clearance.md, "What the falls on 9 cm respond to")
control_timestep: 0.002
v_ref: 1.2
contact_force: 60.0
modes: {standing_time: 0.3, shift_time: 0.6, first_swing_leg: right}
phases: {propel_angle: 0.22616027433502564, max_propulsion: 0.19287567353510848, min_swing: 0.26185709353410963,
  lock_margin: 0.05, landing_offset: -0.2, max_swing: 0.6, min_double_support: 0.046170364495973316}
motor_patterns:
  params: [0.3, 0.7, 0.4590311550143913, 0.2242, 0.4641, 0.18640605065778434]
  lp_duration: 0.25
  ahs_duration: 0.35
  lp_max_torque: 200.0
  ahs_max_torque: 300.0
posture: {pitch_ref: 0.06474682036337251, kp_pitch: 901.3, kd_pitch: 100.0, kp_roll: 1500.0,
  kd_roll: 150.0, kp_yaw: 667.0, kd_yaw: 15.7}
foot_placement: {theta0: 0.20939717338061992, start_theta0: 0.2, ramp_time: 2.0, c_d: -0.0335,
  c_v: 0.23028942005358247, kp: 254.1, kd: 54.19, retraction: 8.103452584723502, max_angle: 0.6,
  clearance_angle: 0.3, kp_swing: 147.02732856580965, kd_swing: 16.4, lat_offset: 0.0253,
  lat_c_v: 0.0, kp_lat: 277.0, kd_lat: 30.7, kp_yaw: 109.4, kd_yaw: 15.0}
knee: {acceptance_angle: 0.10663631170975427, stance_angle: 0.0142, kp_stance: 275.2388804582544,
  kd_stance: 33.21, propel_angle: 0.5346549269072656, kp_propel: 49.32891374771286,
  swing_angle: 1.6, kp_swing: 116.6, kd_swing: 8.0, extend_after: 0.23064495267031979,
  extend_ramp: 0.1777, landing_angle: 0.10762951114150823, kp_extend: 194.9, kd_extend: 20.0,
  c_ground: 3.0}
ankle: {swing_foot_pitch: -0.2087689494588869, kp_swing: 80.0, kd_swing: 4.0, kp_stance: 135.7,
  kd_stance: 20.0, stance_angle: -0.0749989283339276, propel_angle: 0.12464490957974671,
  kp_propel: 159.50898800848518, kp_roll: 40.0, kd_roll: 2.0, standing_gain: 1100.0,
  lateral_gain: 3000.0, standing_offset: -0.05, initiation_lean: 0.08, weight_shift: 0.3,
  initiation_torque: -60.0}
cfv: {kind: 'off', kp: 83.4, ki: 88.5, max_torque: 60.0, update_period: 0.025}
xcom: {step_duration: 0.45}
holds:
  posture: [0.0, 0.0, 0.0, 0.0, 0.1, -0.3, 0.0, -0.1, -0.3]
  kp_abdomen: 400.0
  kd_abdomen: 40.0
  kp_arm: 40.0
  kd_arm: 4.0
