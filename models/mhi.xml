<!--
  Mobile haptic interface (MHI): a holonomic mobile platform (after the Nomad XR4000)
  carrying a 3-DoF impedance haptic arm (after the Omega), held by an operator's hand.

  Frames and names the engine relies on:
    joints    platform_x, platform_y (world-aligned slides), platform_yaw (hinge about z),
              arm_yaw, arm_shoulder, arm_elbow
    bodies    platform, arm_mount (the device's base on the platform: rigid as written, sprung
              slides when a scenario asks for a compliant mount), hand, wall
    sites     arm_base (the haptic device's base frame, on arm_mount), ee (end-effector),
              hand (operator's grip point), world_origin (reference for world-frame actuators)
    actuators platform_vx, platform_vy, platform_wz (velocity servos, world frame),
              arm_fx, arm_fy, arm_fz (end-effector force along the arm_base axes),
              hand_x, hand_y, hand_z (operator arm impedance towards the reference)
    sensors   ee_in_arm_base (end-effector position in the arm_base frame, the encoders' source),
              ee_world (true end-effector position)
    mocap     wall (visual only: the wall is rendered by the impedance controller)

  The grip is rigid: the hand body is welded to the end-effector; the operator's arm
  impedance (stiffness kp, damping kv of the hand_* actuators) pulls the hand towards the
  scripted reference. Contacts are disabled: nothing in this model touches anything, the
  only interaction with the virtual wall is the rendered force.
-->
<mujoco model="mhi">
  <compiler angle="radian" autolimits="true"/>
  <!-- The scenario's timing section sets the step and the integrator (default: RK4 at
       TH = 1 ms, one physics step per haptic tick: a semi-implicit step would lead the
       held force by dt/2 and move every stability boundary; see mhi_mujoco/timing.py). -->
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>

  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <default>
    <geom contype="0" conaffinity="0"/>
    <default class="arm">
      <joint damping="0.002" armature="0.0005" range="-1.3 1.3"/>
      <geom type="capsule" size="0.008" rgba="0.75 0.75 0.78 1"/>
    </default>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="512" height="512"
             rgb1="0.82 0.83 0.85" rgb2="0.72 0.73 0.75"/>
    <material name="floor" texture="grid" texrepeat="8 8"/>
  </asset>

  <worldbody>
    <light pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="5 5 0.05" material="floor"/>
    <site name="world_origin" pos="0 0 0" size="0.01"/>

    <!-- The virtual wall: its local x axis is the inward normal n, its surface the x = 0 plane. -->
    <body name="wall" mocap="true" pos="3 0 0.9">
      <geom name="wall_panel" type="box" size="0.005 0.8 0.35" pos="0.005 0 0"
            rgba="0.85 0.35 0.25 0.45"/>
    </body>

    <!-- Holonomic platform, about the Nomad XR4000: 150 kg, 0.6 m across, 0.75 m tall. -->
    <body name="platform" pos="0 0 0.05">
      <joint name="platform_x" type="slide" axis="1 0 0" damping="5"/>
      <joint name="platform_y" type="slide" axis="0 1 0" damping="5"/>
      <joint name="platform_yaw" type="hinge" axis="0 0 1" damping="1"/>
      <inertial pos="0 0 0.3" mass="150" diaginertia="13 13 7"/>
      <geom name="platform_chassis" type="cylinder" size="0.3 0.3" pos="0 0 0.3"
            rgba="0.25 0.3 0.38 1"/>
      <geom name="platform_top" type="box" size="0.2 0.15 0.06" pos="0.12 0 0.66"
            rgba="0.2 0.2 0.22 1"/>
      <geom name="platform_heading" type="box" size="0.05 0.02 0.005" pos="0.25 0 0.605"
            rgba="0.95 0.8 0.2 1"/>

      <!-- The device's mount on the platform: rigid here (a body without joints). A
           scenario's device.mount_stiffness_n_per_m gives it three sprung slides. -->
      <body name="arm_mount" pos="0.2 0 0.85">
        <!-- Haptic device base frame: x forward, z up; the workspace centre is at q = 0. -->
        <site name="arm_base" pos="0 0 0" size="0.012" rgba="0.2 0.8 0.3 1"/>
        <geom name="arm_pedestal" type="cylinder" size="0.04 0.065" pos="0 0 -0.065" mass="0"
              rgba="0.15 0.15 0.15 1"/>

        <!-- 3-DoF arm, about the Omega's translational workspace (about 16 cm across). -->
        <body name="arm_turret" pos="0 0 0" gravcomp="1">
          <joint name="arm_yaw" class="arm" axis="0 0 1"/>
          <inertial pos="0 0 0" mass="0.05" diaginertia="2e-5 2e-5 2e-5"/>
          <geom name="arm_turret_geom" type="cylinder" size="0.025 0.015" rgba="0.3 0.3 0.32 1"/>
          <body name="arm_upper" pos="0 0 0" gravcomp="1">
            <joint name="arm_shoulder" class="arm" axis="0 1 0"/>
            <inertial pos="0.065 0 0" mass="0.04" diaginertia="1e-6 6e-5 6e-5"/>
            <geom name="arm_upper_link" class="arm" fromto="0 0 0 0.13 0 0"/>
            <body name="arm_fore" pos="0.13 0 0" gravcomp="1">
              <joint name="arm_elbow" class="arm" axis="0 1 0"/>
              <inertial pos="0 0 -0.065" mass="0.04" diaginertia="6e-5 6e-5 1e-6"/>
              <geom name="arm_fore_link" class="arm" fromto="0 0 0 0 0 -0.13"/>
              <body name="end_effector" pos="0 0 -0.13" gravcomp="1">
                <inertial pos="0 0 0" mass="0.03" diaginertia="4e-6 4e-6 4e-6"/>
                <site name="ee" size="0.006" rgba="0.1 0.5 0.95 1"/>
                <geom name="ee_knob" type="sphere" size="0.014" rgba="0.1 0.5 0.95 1"/>
                <!-- The operator's hand, gripping the knob (rigid grip). -->
                <body name="hand" pos="0 0 0.0" gravcomp="1">
                  <inertial pos="0 0 0" mass="0.5" diaginertia="5e-4 5e-4 5e-4"/>
                  <site name="hand" size="0.005"/>
                  <geom name="hand_geom" type="ellipsoid" size="0.045 0.035 0.025" pos="0 0 0.02"
                        rgba="0.93 0.76 0.62 0.8"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Platform wheel servos: velocity commands in the world frame (the slides precede the
         hinge, so their axes are world-aligned). kv / mass gives a 50 ms servo time constant. -->
    <velocity name="platform_vx" joint="platform_x" kv="3000" ctrlrange="-0.4 0.4" forcerange="-600 600"/>
    <velocity name="platform_vy" joint="platform_y" kv="3000" ctrlrange="-0.4 0.4" forcerange="-600 600"/>
    <velocity name="platform_wz" joint="platform_yaw" kv="140" ctrlrange="-1.5 1.5" forcerange="-200 200"/>

    <!-- Haptic arm: end-effector force along the arm_base axes, mapped to joint torques by
         MuJoCo's site transmission (J^T F). The device limit is enforced by the controller. -->
    <motor name="arm_fx" site="ee" refsite="arm_base" gear="1 0 0 0 0 0"/>
    <motor name="arm_fy" site="ee" refsite="arm_base" gear="0 1 0 0 0 0"/>
    <motor name="arm_fz" site="ee" refsite="arm_base" gear="0 0 1 0 0 0"/>

    <!-- Operator arm impedance: F = kp (ctrl - x_hand) - kv v_hand along the world axes.
         kp and kv are overwritten per trial from the scenario's operator section. -->
    <position name="hand_x" site="hand" refsite="world_origin" gear="1 0 0 0 0 0" kp="300" kv="10"/>
    <position name="hand_y" site="hand" refsite="world_origin" gear="0 1 0 0 0 0" kp="300" kv="10"/>
    <position name="hand_z" site="hand" refsite="world_origin" gear="0 0 1 0 0 0" kp="300" kv="10"/>
  </actuator>

  <sensor>
    <framepos name="ee_in_arm_base" objtype="site" objname="ee" reftype="site" refname="arm_base"/>
    <framepos name="ee_world" objtype="site" objname="ee"/>
  </sensor>
</mujoco>
