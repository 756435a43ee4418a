<!--
  Unitree AlienGo for GuRO-rs: primitive collision geoms, no meshes.

  Numbers from Unitree's published AlienGo URDF (unitree_ros, aliengo_description, 2022):
  link masses, COMs and (diagonal) inertias, joint placements, axes, ranges and efforts.
  Deviations, each on purpose:
    * calf collision box shortened to 0.21 m so the foot sphere is the only thing that touches
      the ground in normal walking (the URDF box reaches the foot centre);
    * joint armature 0.01 kg m^2 stands in for the reflected rotor inertia (rotor point masses omitted);
    * actuators are MuJoCo `position` servos (kp 200, kv 4; softer servos
      cannot hold the standing pose on the 15° incline) on joint-angle targets with force
      limits equal to the URDF efforts, control range equal to the joint range.

  Joint / actuator order (the action order everywhere in GuRO-rs):
    FR_hip FR_thigh FR_calf  FL_hip FL_thigh FL_calf  RR_hip RR_thigh RR_calf  RL_hip RL_thigh RL_calf
  x forward, z up. The robot geoms have contype 1 / conaffinity 0 and the terrain contype 0 /
  conaffinity 1: the robot collides with the world, never with itself.
-->
<mujoco model="aliengo">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.004" integrator="implicitfast" cone="elliptic" impratio="100"/>

  <default>
    <default class="aliengo">
      <joint damping="0.1" armature="0.01" frictionloss="0.05"/>
      <position kp="200" kv="4"/>
      <default class="hip">
        <joint axis="1 0 0" range="-1.2217 1.2217"/>
        <position ctrlrange="-1.2217 1.2217" forcerange="-35.278 35.278"/>
      </default>
      <default class="thigh">
        <joint axis="0 1 0" range="-0.524 3.927"/>
        <position ctrlrange="-0.524 3.927" forcerange="-35.278 35.278"/>
      </default>
      <default class="calf">
        <joint axis="0 1 0" range="-2.7751 -0.6458"/>
        <position ctrlrange="-2.7751 -0.6458" forcerange="-44.4 44.4"/>
      </default>
      <default class="collision">
        <geom contype="1" conaffinity="0" condim="3" friction="0.8" rgba="0.25 0.25 0.28 1"/>
      </default>
      <default class="foot">
        <geom type="sphere" size="0.0265" contype="1" conaffinity="0" condim="3" friction="0.8"
              solimp="0.9 0.95 0.001" rgba="0.1 0.1 0.1 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="trunk" pos="0 0 0.425" childclass="aliengo">
      <freejoint name="root"/>
      <inertial pos="0.0088 0.0038 0.0003" mass="11.644" diaginertia="0.05194 0.24694 0.27095"/>
      <geom name="trunk" class="collision" type="box" size="0.3235 0.075 0.056" rgba="0.85 0.65 0.1 1"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <body name="FR_hip" pos="0.2407 -0.051 0">
        <inertial pos="-0.0222 -0.0151 0" mass="1.993" diaginertia="0.002446 0.003925 0.004147"/>
        <joint name="FR_hip_joint" class="hip"/>
        <geom name="FR_hip" class="collision" type="cylinder" size="0.046 0.0209" pos="0 -0.083 0" zaxis="0 1 0"/>
        <body name="FR_thigh" pos="0 -0.0868 0">
          <inertial pos="-0.0056 0.0039 -0.0482" mass="0.639" diaginertia="0.004173 0.004343 0.000343"/>
          <joint name="FR_thigh_joint" class="thigh"/>
          <geom name="FR_thigh" class="collision" type="box" size="0.0215 0.0187 0.125" pos="0 0 -0.125"/>
          <body name="FR_calf" pos="0 0 -0.25">
            <inertial pos="0.0028 0 -0.1425" mass="0.207" diaginertia="0.002130 0.002140 0.0000376"/>
            <joint name="FR_calf_joint" class="calf"/>
            <geom name="FR_calf" class="collision" type="box" size="0.008 0.0104 0.105" pos="0 0 -0.115"/>
            <body name="FR_foot" pos="0 0 -0.25">
              <inertial pos="0 0 0" mass="0.06" diaginertia="1.6e-5 1.6e-5 1.6e-5"/>
              <geom name="FR_foot" class="foot"/>
              <site name="FR_foot" size="0.01"/>
            </body>
          </body>
        </body>
      </body>
      <body name="FL_hip" pos="0.2407 0.051 0">
        <inertial pos="-0.0222 0.0151 0" mass="1.993" diaginertia="0.002446 0.003925 0.004147"/>
        <joint name="FL_hip_joint" class="hip"/>
        <geom name="FL_hip" class="collision" type="cylinder" size="0.046 0.0209" pos="0 0.083 0" zaxis="0 1 0"/>
        <body name="FL_thigh" pos="0 0.0868 0">
          <inertial pos="-0.0056 -0.0039 -0.0482" mass="0.639" diaginertia="0.004173 0.004343 0.000343"/>
          <joint name="FL_thigh_joint" class="thigh"/>
          <geom name="FL_thigh" class="collision" type="box" size="0.0215 0.0187 0.125" pos="0 0 -0.125"/>
          <body name="FL_calf" pos="0 0 -0.25">
            <inertial pos="0.0028 0 -0.1425" mass="0.207" diaginertia="0.002130 0.002140 0.0000376"/>
            <joint name="FL_calf_joint" class="calf"/>
            <geom name="FL_calf" class="collision" type="box" size="0.008 0.0104 0.105" pos="0 0 -0.115"/>
            <body name="FL_foot" pos="0 0 -0.25">
              <inertial pos="0 0 0" mass="0.06" diaginertia="1.6e-5 1.6e-5 1.6e-5"/>
              <geom name="FL_foot" class="foot"/>
              <site name="FL_foot" size="0.01"/>
            </body>
          </body>
        </body>
      </body>
      <body name="RR_hip" pos="-0.2407 -0.051 0">
        <inertial pos="0.0222 -0.0151 0" mass="1.993" diaginertia="0.002446 0.003925 0.004147"/>
        <joint name="RR_hip_joint" class="hip"/>
        <geom name="RR_hip" class="collision" type="cylinder" size="0.046 0.0209" pos="0 -0.083 0" zaxis="0 1 0"/>
        <body name="RR_thigh" pos="0 -0.0868 0">
          <inertial pos="-0.0056 0.0039 -0.0482" mass="0.639" diaginertia="0.004173 0.004343 0.000343"/>
          <joint name="RR_thigh_joint" class="thigh"/>
          <geom name="RR_thigh" class="collision" type="box" size="0.0215 0.0187 0.125" pos="0 0 -0.125"/>
          <body name="RR_calf" pos="0 0 -0.25">
            <inertial pos="0.0028 0 -0.1425" mass="0.207" diaginertia="0.002130 0.002140 0.0000376"/>
            <joint name="RR_calf_joint" class="calf"/>
            <geom name="RR_calf" class="collision" type="box" size="0.008 0.0104 0.105" pos="0 0 -0.115"/>
            <body name="RR_foot" pos="0 0 -0.25">
              <inertial pos="0 0 0" mass="0.06" diaginertia="1.6e-5 1.6e-5 1.6e-5"/>
              <geom name="RR_foot" class="foot"/>
              <site name="RR_foot" size="0.01"/>
            </body>
          </body>
        </body>
      </body>
      <body name="RL_hip" pos="-0.2407 0.051 0">
        <inertial pos="0.0222 0.0151 0" mass="1.993" diaginertia="0.002446 0.003925 0.004147"/>
        <joint name="RL_hip_joint" class="hip"/>
        <geom name="RL_hip" class="collision" type="cylinder" size="0.046 0.0209" pos="0 0.083 0" zaxis="0 1 0"/>
        <body name="RL_thigh" pos="0 0.0868 0">
          <inertial pos="-0.0056 -0.0039 -0.0482" mass="0.639" diaginertia="0.004173 0.004343 0.000343"/>
          <joint name="RL_thigh_joint" class="thigh"/>
          <geom name="RL_thigh" class="collision" type="box" size="0.0215 0.0187 0.125" pos="0 0 -0.125"/>
          <body name="RL_calf" pos="0 0 -0.25">
            <inertial pos="0.0028 0 -0.1425" mass="0.207" diaginertia="0.002130 0.002140 0.0000376"/>
            <joint name="RL_calf_joint" class="calf"/>
            <geom name="RL_calf" class="collision" type="box" size="0.008 0.0104 0.105" pos="0 0 -0.115"/>
            <body name="RL_foot" pos="0 0 -0.25">
              <inertial pos="0 0 0" mass="0.06" diaginertia="1.6e-5 1.6e-5 1.6e-5"/>
              <geom name="RL_foot" class="foot"/>
              <site name="RL_foot" size="0.01"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="FR_hip" joint="FR_hip_joint" class="hip"/>
    <position name="FR_thigh" joint="FR_thigh_joint" class="thigh"/>
    <position name="FR_calf" joint="FR_calf_joint" class="calf"/>
    <position name="FL_hip" joint="FL_hip_joint" class="hip"/>
    <position name="FL_thigh" joint="FL_thigh_joint" class="thigh"/>
    <position name="FL_calf" joint="FL_calf_joint" class="calf"/>
    <position name="RR_hip" joint="RR_hip_joint" class="hip"/>
    <position name="RR_thigh" joint="RR_thigh_joint" class="thigh"/>
    <position name="RR_calf" joint="RR_calf_joint" class="calf"/>
    <position name="RL_hip" joint="RL_hip_joint" class="hip"/>
    <position name="RL_thigh" joint="RL_thigh_joint" class="thigh"/>
    <position name="RL_calf" joint="RL_calf_joint" class="calf"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0 0.425 1 0 0 0 0 0.67 -1.3 0 0.67 -1.3 0 0.67 -1.3 0 0.67 -1.3" ctrl="0 0.67 -1.3 0 0.67 -1.3 0 0.67 -1.3 0 0.67 -1.3"/>
  </keyframe>
</mujoco>
