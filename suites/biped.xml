<!--
  The b4lc_torch biped: a 3D humanoid, 1.80 m tall, 75 kg, 21 actuated hinge joints.

  Segment lengths and masses follow Winter's anthropometric tables (Biomechanics and Motor
  Control of Human Movement, Table 4.1) for H = 1.80 m, M = 75 kg:
    ankle height 0.039H = 0.070   knee height 0.285H = 0.513   hip height 0.530H = 0.954
    shoulder height 0.818H = 1.472 (placed at 1.44, the acromion-to-joint offset)
    upper arm 0.186H = 0.335      forearm + hand 0.254H -> 0.33 (hand half-closed)
    masses: pelvis 0.142M = 10.6, abdomen + thorax 0.355M = 26.6, head + neck 0.081M = 6.1,
            upper arm 0.028M = 2.1, forearm + hand 0.022M = 1.65, thigh 0.100M = 7.5,
            shank 0.0465M = 3.49, foot 0.0145M = 1.09                 total 75.1 kg
  Feet are flat boxes 0.26 x 0.10 m (heel 5 cm behind the ankle) so that an ankle push-off has a
  toe to roll over; capsule feet could not carry 1.2 m/s walking in a probe.

  Sign conventions (all sagittal joints turn about +y, the robot's left):
    hip_y  > 0: extension (thigh backward)   < 0: flexion (Active Hip Swing pulls it negative)
    knee   > 0: flexion
    ankle_y> 0: plantar-flexion (Leg Propel pushes it positive)
    hip_x  > 0: foot moves to +y (abduction of the left leg, adduction of the right leg)
  Actuators are ideal torque motors; ctrl is the joint torque in N m (gear 1), clipped to ctrlrange:
    hip_y 300, knee 250, ankle_y 200, hip_x 200, hip_z 100, ankle_x 100,
    abdomen_y / abdomen_x 200, abdomen_z 100, shoulders 60, elbows 40.
  Joint order (qpos[7:], qvel[6:]) equals actuator order: left leg, right leg, abdomen, arms.
  Only the robot against the ground collides (contype 2 / floor conaffinity 2): no self-contacts.
-->
<mujoco model="b4lc_biped">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast"/>

  <visual>
    <global offwidth="640" offheight="480"/>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/>
    <quality shadowsize="2048"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.2 0.3 0.4" rgb2="0.3 0.4 0.5"
             width="300" height="300" mark="edge" markrgb="0.2 0.3 0.4"/>
    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true" reflectance="0.1"/>
    <material name="body" rgba="0.75 0.6 0.45 1"/>
    <material name="foot" rgba="0.3 0.3 0.35 1"/>
    <material name="terrain" rgba="0.45 0.5 0.35 1"/>
    <!-- 30 m x 4 m of rough ground, 2.5 cm x 5 cm cells; heights are written per episode. -->
    <hfield name="terrain" nrow="81" ncol="1201" size="15 2 0.04 0.05"/>
  </asset>

  <default>
    <joint armature="0.02" damping="0.5" limited="true"/>
    <geom contype="2" conaffinity="0" condim="3" friction="1.0 0.02 0.002" material="body"/>
    <motor ctrllimited="true"/>
    <site group="3" rgba="1 0 0 0.3"/>
    <default class="arm">
      <joint damping="3"/>
    </default>
    <default class="touch">
      <site type="box" group="4" rgba="0 1 0 0.2"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 6" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="60 10 0.1" material="grid" contype="1" conaffinity="2"/>
    <!-- The rough model (suites.biped.get_model_and_assets) lifts this patch to just under the floor. -->
    <geom name="terrain" type="hfield" hfield="terrain" pos="14 0 -10" material="terrain"
          contype="0" conaffinity="0"/>

    <body name="pelvis" pos="0 0 0.954">
      <camera name="side" pos="0 -3.2 0.0" xyaxes="1 0 0 0 0 1" mode="trackcom"/>
      <camera name="back" pos="-4 0 0.4" xyaxes="0 -1 0 0.1 0 1" mode="trackcom"/>
      <freejoint name="root"/>
      <site name="pelvis" size="0.02"/>
      <geom name="pelvis" type="box" pos="0 0 0.03" size="0.09 0.15 0.07" mass="10.6"/>

      <body name="thigh_left" pos="0 0.09 0">
        <joint name="hip_x_left" axis="1 0 0" range="-0.6 0.6"/>
        <joint name="hip_z_left" axis="0 0 1" range="-0.6 0.6"/>
        <joint name="hip_y_left" axis="0 1 0" range="-2.0 0.6"/>
        <geom name="thigh_left" type="capsule" fromto="0 0 -0.02 0 0 -0.40" size="0.07" mass="7.5"/>
        <body name="shin_left" pos="0 0 -0.441">
          <joint name="knee_left" axis="0 1 0" range="-0.05 2.4"/>
          <geom name="shin_left" type="capsule" fromto="0 0 -0.02 0 0 -0.38" size="0.05" mass="3.49"/>
          <body name="foot_left" pos="0 0 -0.443">
            <joint name="ankle_y_left" axis="0 1 0" range="-0.7 0.8"/>
            <joint name="ankle_x_left" axis="1 0 0" range="-0.5 0.5"/>
            <geom name="foot_left" type="box" pos="0.08 0 -0.045" size="0.13 0.05 0.025"
                  mass="1.09" material="foot"/>
            <site name="sole_left" pos="0.08 0 -0.07" size="0.01"/>
            <site name="heel_left" class="touch" pos="-0.005 0 -0.07" size="0.057 0.06 0.02"/>
            <site name="toe_left" class="touch" pos="0.135 0 -0.07" size="0.087 0.06 0.02"/>
          </body>
        </body>
      </body>

      <body name="thigh_right" pos="0 -0.09 0">
        <joint name="hip_x_right" axis="1 0 0" range="-0.6 0.6"/>
        <joint name="hip_z_right" axis="0 0 1" range="-0.6 0.6"/>
        <joint name="hip_y_right" axis="0 1 0" range="-2.0 0.6"/>
        <geom name="thigh_right" type="capsule" fromto="0 0 -0.02 0 0 -0.40" size="0.07" mass="7.5"/>
        <body name="shin_right" pos="0 0 -0.441">
          <joint name="knee_right" axis="0 1 0" range="-0.05 2.4"/>
          <geom name="shin_right" type="capsule" fromto="0 0 -0.02 0 0 -0.38" size="0.05" mass="3.49"/>
          <body name="foot_right" pos="0 0 -0.443">
            <joint name="ankle_y_right" axis="0 1 0" range="-0.7 0.8"/>
            <joint name="ankle_x_right" axis="1 0 0" range="-0.5 0.5"/>
            <geom name="foot_right" type="box" pos="0.08 0 -0.045" size="0.13 0.05 0.025"
                  mass="1.09" material="foot"/>
            <site name="sole_right" pos="0.08 0 -0.07" size="0.01"/>
            <site name="heel_right" class="touch" pos="-0.005 0 -0.07" size="0.057 0.06 0.02"/>
            <site name="toe_right" class="touch" pos="0.135 0 -0.07" size="0.087 0.06 0.02"/>
          </body>
        </body>
      </body>

      <body name="torso" pos="0 0 0.10">
        <joint name="abdomen_z" axis="0 0 1" range="-0.6 0.6" damping="2"/>
        <joint name="abdomen_y" axis="0 1 0" range="-0.5 0.8" damping="2"/>
        <joint name="abdomen_x" axis="1 0 0" range="-0.4 0.4" damping="2"/>
        <site name="torso" pos="0 0 0.2" size="0.02"/>
        <geom name="torso" type="box" pos="0 0 0.22" size="0.10 0.16 0.21" mass="26.6"/>
        <geom name="head" type="sphere" pos="0 0 0.646" size="0.10" mass="5.3"/>
        <geom name="neck" type="capsule" fromto="0 0 0.43 0 0 0.54" size="0.05" mass="0.8"/>

        <body name="upper_arm_left" pos="0 0.21 0.386">
          <joint name="shoulder_y_left" class="arm" axis="0 1 0" range="-1.5 1.0"/>
          <joint name="shoulder_x_left" class="arm" axis="1 0 0" range="-0.2 1.2"/>
          <geom name="upper_arm_left" type="capsule" fromto="0 0 0 0 0 -0.30" size="0.04" mass="2.1"/>
          <body name="lower_arm_left" pos="0 0 -0.335">
            <joint name="elbow_left" class="arm" axis="0 1 0" range="-2.4 0.0"/>
            <geom name="lower_arm_left" type="capsule" fromto="0 0 0 0 0 -0.30" size="0.035"
                  mass="1.65"/>
          </body>
        </body>

        <body name="upper_arm_right" pos="0 -0.21 0.386">
          <joint name="shoulder_y_right" class="arm" axis="0 1 0" range="-1.5 1.0"/>
          <joint name="shoulder_x_right" class="arm" axis="1 0 0" range="-1.2 0.2"/>
          <geom name="upper_arm_right" type="capsule" fromto="0 0 0 0 0 -0.30" size="0.04" mass="2.1"/>
          <body name="lower_arm_right" pos="0 0 -0.335">
            <joint name="elbow_right" class="arm" axis="0 1 0" range="-2.4 0.0"/>
            <geom name="lower_arm_right" type="capsule" fromto="0 0 0 0 0 -0.30" size="0.035"
                  mass="1.65"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="hip_x_left" joint="hip_x_left" ctrlrange="-200 200"/>
    <motor name="hip_z_left" joint="hip_z_left" ctrlrange="-100 100"/>
    <motor name="hip_y_left" joint="hip_y_left" ctrlrange="-300 300"/>
    <motor name="knee_left" joint="knee_left" ctrlrange="-250 250"/>
    <motor name="ankle_y_left" joint="ankle_y_left" ctrlrange="-200 200"/>
    <motor name="ankle_x_left" joint="ankle_x_left" ctrlrange="-100 100"/>
    <motor name="hip_x_right" joint="hip_x_right" ctrlrange="-200 200"/>
    <motor name="hip_z_right" joint="hip_z_right" ctrlrange="-100 100"/>
    <motor name="hip_y_right" joint="hip_y_right" ctrlrange="-300 300"/>
    <motor name="knee_right" joint="knee_right" ctrlrange="-250 250"/>
    <motor name="ankle_y_right" joint="ankle_y_right" ctrlrange="-200 200"/>
    <motor name="ankle_x_right" joint="ankle_x_right" ctrlrange="-100 100"/>
    <motor name="abdomen_z" joint="abdomen_z" ctrlrange="-100 100"/>
    <motor name="abdomen_y" joint="abdomen_y" ctrlrange="-200 200"/>
    <motor name="abdomen_x" joint="abdomen_x" ctrlrange="-200 200"/>
    <motor name="shoulder_y_left" joint="shoulder_y_left" ctrlrange="-60 60"/>
    <motor name="shoulder_x_left" joint="shoulder_x_left" ctrlrange="-60 60"/>
    <motor name="elbow_left" joint="elbow_left" ctrlrange="-40 40"/>
    <motor name="shoulder_y_right" joint="shoulder_y_right" ctrlrange="-60 60"/>
    <motor name="shoulder_x_right" joint="shoulder_x_right" ctrlrange="-60 60"/>
    <motor name="elbow_right" joint="elbow_right" ctrlrange="-40 40"/>
  </actuator>

  <sensor>
    <subtreecom name="com" body="pelvis"/>
    <subtreelinvel name="com_vel" body="pelvis"/>
    <framequat name="torso_quat" objtype="site" objname="torso"/>
    <frameangvel name="torso_angvel" objtype="site" objname="torso"/>
    <frameangvel name="pelvis_angvel" objtype="site" objname="pelvis"/>
    <framepos name="sole_left" objtype="site" objname="sole_left"/>
    <framepos name="sole_right" objtype="site" objname="sole_right"/>
    <framelinvel name="sole_vel_left" objtype="site" objname="sole_left"/>
    <framelinvel name="sole_vel_right" objtype="site" objname="sole_right"/>
    <!-- net contact force on each foot, world frame (the ground reaction force a force plate reads) -->
    <contact name="grf_left" body1="foot_left" data="force" reduce="netforce"/>
    <contact name="grf_right" body1="foot_right" data="force" reduce="netforce"/>
    <touch name="heel_left" site="heel_left"/>
    <touch name="toe_left" site="toe_left"/>
    <touch name="heel_right" site="heel_right"/>
    <touch name="toe_right" site="toe_right"/>
  </sensor>
</mujoco>
