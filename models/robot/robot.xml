<!--
  fiasco-sim robot: a Pepper-like wheeled humanoid, about 1.22 m tall.

  Interface (stable; the scene builder and fiasco_sim.sim rely on these names; when the model
  is attached with dm_control.mjcf every name gets the prefix "robot/"):

  bodies     base (holonomic base + torso), left_upper_arm, left_forearm, right_upper_arm,
             right_forearm, neck, head
  joints     base_x, base_y (slide, world x / y), base_yaw (hinge about z): the planar base;
             left_shoulder_pitch, left_shoulder_roll, left_elbow,
             right_shoulder_pitch, right_shoulder_roll, right_elbow,
             head_pan (about z, + turns left), head_tilt (about y, + looks down)
  actuators  base_vx, base_vy, base_wz: velocity actuators on base_x / base_y / base_yaw
             (world-frame velocities, m/s and rad/s; the sim turns robot-frame commands into
             these); position actuators left_shoulder_pitch, left_shoulder_roll, left_elbow,
             right_shoulder_pitch, right_shoulder_roll, right_elbow, head_pan, head_tilt
             (radians, same names as their joints)
  shoulder pitch: 0 = arm hanging down, + raises the arm forward (pi/2 points straight ahead)
  shoulder roll:  + moves the arm to the robot's left (+y), - to its right
  camera     head_camera: RGB(-D, segmentation) camera, fovy 60 deg, at 1.15 m with head
             pan = tilt = 0, looking along the base's +x axis
  sites      range_00 .. range_59: rangefinder beams (each site's +z axis is the beam) at
             0.30 m height on the base axis, beam i at yaw 6*i degrees (robot frame,
             counter-clockwise from +x); readings are distances from the base axis, -1 when
             nothing is hit. left_hand, right_hand: finger tips; head_center
  sensors    range_00 .. range_59 (rangefinder on the sites of the same name)
  geoms      every solid part has a collision geom of class "robot_collision"
             (contype 2, conaffinity 1: it collides with default geoms of the world
             (contype = conaffinity = 1) but not with the robot's own parts);
             base_collision is the base cylinder, radius 0.25 m. Collision geoms are
             drawn (geom group 1); visual-only parts use class "robot_visual" (group 2,
             no collisions, massless). Sites are in group 5 (hidden by default).
  The base geoms sit 1 cm above z = 0, so the base never touches the floor: it glides on its
  planar joints, which is what a holonomic base with omni wheels does.
-->
<mujoco model="robot">
  <compiler angle="radian" autolimits="true"/>
  <option integrator="implicitfast" timestep="0.005"/>

  <default>
    <default class="robot">
      <joint damping="2" armature="0.01"/>
      <position kp="40" dampratio="1"/>
      <default class="robot_collision">
        <geom contype="2" conaffinity="1" condim="3" friction="0.6 0.005 0.0001" group="1" rgba="0.9 0.9 0.92 1"/>
      </default>
      <default class="robot_visual">
        <geom contype="0" conaffinity="0" density="0" group="2" rgba="0.95 0.95 0.97 1"/>
      </default>
      <default class="range_site">
        <site type="sphere" size="0.005" pos="0 0 0.3" group="5" rgba="1 0.2 0.2 0.5"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="robot_white" rgba="0.93 0.93 0.95 1" specular="0.3" shininess="0.3"/>
    <material name="robot_dark" rgba="0.15 0.15 0.18 1"/>
    <material name="robot_eye" rgba="0.2 0.6 1.0 1" emission="0.6"/>
  </asset>

  <worldbody>
    <body name="base" childclass="robot">
      <joint name="base_x" type="slide" axis="1 0 0" damping="1" armature="0"/>
      <joint name="base_y" type="slide" axis="0 1 0" damping="1" armature="0"/>
      <joint name="base_yaw" type="hinge" axis="0 0 1" damping="2" armature="0"/>
      <!-- base: a skirt cylinder on the floor (the wheels are hidden inside) -->
      <geom name="base_collision" class="robot_collision" type="cylinder" size="0.25 0.17" pos="0 0 0.18"
            mass="20" material="robot_white"/>
      <geom name="base_bumper" class="robot_visual" type="cylinder" size="0.255 0.02" pos="0 0 0.05" material="robot_dark"/>
      <!-- torso: hips, trunk and chest -->
      <geom name="hip_collision" class="robot_collision" type="capsule" size="0.14" fromto="0 0 0.36 0 0 0.58"
            mass="5" material="robot_white"/>
      <geom name="chest_collision" class="robot_collision" type="box" size="0.11 0.16 0.14" pos="0 0 0.82"
            mass="4" material="robot_white"/>
      <geom name="chest_screen" class="robot_visual" type="box" size="0.005 0.08 0.06" pos="0.111 0 0.8" material="robot_dark"/>
      <site name="base_center" type="sphere" size="0.01" pos="0 0 0.3" group="5"/>

      <body name="left_upper_arm" pos="0 0.2 0.92" gravcomp="1">
        <joint name="left_shoulder_pitch" type="hinge" axis="0 -1 0" range="-1.0 3.1"/>
        <joint name="left_shoulder_roll" type="hinge" axis="1 0 0" range="-0.5 1.6"/>
        <geom name="left_shoulder_collision" class="robot_collision" type="sphere" size="0.05" mass="0.3" material="robot_white"/>
        <geom name="left_upper_arm_collision" class="robot_collision" type="capsule" size="0.04" fromto="0 0 0 0 0 -0.25"
              mass="0.8" material="robot_white"/>
        <body name="left_forearm" pos="0 0 -0.25" gravcomp="1">
          <joint name="left_elbow" type="hinge" axis="0 -1 0" range="0 1.6"/>
          <geom name="left_forearm_collision" class="robot_collision" type="capsule" size="0.035" fromto="0 0 0 0 0 -0.22"
                mass="0.5" material="robot_white"/>
          <geom name="left_hand_collision" class="robot_collision" type="sphere" size="0.04" pos="0 0 -0.25" mass="0.2" material="robot_dark"/>
          <site name="left_hand" type="sphere" size="0.01" pos="0 0 -0.29" group="5"/>
        </body>
      </body>

      <body name="right_upper_arm" pos="0 -0.2 0.92" gravcomp="1">
        <joint name="right_shoulder_pitch" type="hinge" axis="0 -1 0" range="-1.0 3.1"/>
        <joint name="right_shoulder_roll" type="hinge" axis="1 0 0" range="-1.6 0.5"/>
        <geom name="right_shoulder_collision" class="robot_collision" type="sphere" size="0.05" mass="0.3" material="robot_white"/>
        <geom name="right_upper_arm_collision" class="robot_collision" type="capsule" size="0.04" fromto="0 0 0 0 0 -0.25"
              mass="0.8" material="robot_white"/>
        <body name="right_forearm" pos="0 0 -0.25" gravcomp="1">
          <joint name="right_elbow" type="hinge" axis="0 -1 0" range="0 1.6"/>
          <geom name="right_forearm_collision" class="robot_collision" type="capsule" size="0.035" fromto="0 0 0 0 0 -0.22"
                mass="0.5" material="robot_white"/>
          <geom name="right_hand_collision" class="robot_collision" type="sphere" size="0.04" pos="0 0 -0.25" mass="0.2" material="robot_dark"/>
          <site name="right_hand" type="sphere" size="0.01" pos="0 0 -0.29" group="5"/>
        </body>
      </body>

      <body name="neck" pos="0 0 0.98" gravcomp="1">
        <joint name="head_pan" type="hinge" axis="0 0 1" range="-2.0 2.0"/>
        <geom name="neck_collision" class="robot_collision" type="cylinder" size="0.04 0.03" pos="0 0 0.03" mass="0.3" material="robot_dark"/>
        <body name="head" pos="0 0 0.15" gravcomp="1">
          <joint name="head_tilt" type="hinge" axis="0 1 0" range="-0.6 0.8"/>
          <geom name="head_collision" class="robot_collision" type="sphere" size="0.1" mass="1.2" material="robot_white"/>
          <geom name="left_eye" class="robot_visual" type="sphere" size="0.018" pos="0.085 0.04 0.02" material="robot_eye"/>
          <geom name="right_eye" class="robot_visual" type="sphere" size="0.018" pos="0.085 -0.04 0.02" material="robot_eye"/>
          <site name="head_center" type="sphere" size="0.01" group="5"/>
          <camera name="head_camera" pos="0.105 0 0.02" xyaxes="0 -1 0 0 0 1" fovy="60"/>
        </body>
      </body>

      <!-- laser-like range sensors: 60 beams fanned over 360 deg at 0.30 m -->
      <site name="range_00" class="range_site" zaxis="1.000000 0.000000 0"/>
      <site name="range_01" class="range_site" zaxis="0.994522 0.104528 0"/>
      <site name="range_02" class="range_site" zaxis="0.978148 0.207912 0"/>
      <site name="range_03" class="range_site" zaxis="0.951057 0.309017 0"/>
      <site name="range_04" class="range_site" zaxis="0.913545 0.406737 0"/>
      <site name="range_05" class="range_site" zaxis="0.866025 0.500000 0"/>
      <site name="range_06" class="range_site" zaxis="0.809017 0.587785 0"/>
      <site name="range_07" class="range_site" zaxis="0.743145 0.669131 0"/>
      <site name="range_08" class="range_site" zaxis="0.669131 0.743145 0"/>
      <site name="range_09" class="range_site" zaxis="0.587785 0.809017 0"/>
      <site name="range_10" class="range_site" zaxis="0.500000 0.866025 0"/>
      <site name="range_11" class="range_site" zaxis="0.406737 0.913545 0"/>
      <site name="range_12" class="range_site" zaxis="0.309017 0.951057 0"/>
      <site name="range_13" class="range_site" zaxis="0.207912 0.978148 0"/>
      <site name="range_14" class="range_site" zaxis="0.104528 0.994522 0"/>
      <site name="range_15" class="range_site" zaxis="0.000000 1.000000 0"/>
      <site name="range_16" class="range_site" zaxis="-0.104528 0.994522 0"/>
      <site name="range_17" class="range_site" zaxis="-0.207912 0.978148 0"/>
      <site name="range_18" class="range_site" zaxis="-0.309017 0.951057 0"/>
      <site name="range_19" class="range_site" zaxis="-0.406737 0.913545 0"/>
      <site name="range_20" class="range_site" zaxis="-0.500000 0.866025 0"/>
      <site name="range_21" class="range_site" zaxis="-0.587785 0.809017 0"/>
      <site name="range_22" class="range_site" zaxis="-0.669131 0.743145 0"/>
      <site name="range_23" class="range_site" zaxis="-0.743145 0.669131 0"/>
      <site name="range_24" class="range_site" zaxis="-0.809017 0.587785 0"/>
      <site name="range_25" class="range_site" zaxis="-0.866025 0.500000 0"/>
      <site name="range_26" class="range_site" zaxis="-0.913545 0.406737 0"/>
      <site name="range_27" class="range_site" zaxis="-0.951057 0.309017 0"/>
      <site name="range_28" class="range_site" zaxis="-0.978148 0.207912 0"/>
      <site name="range_29" class="range_site" zaxis="-0.994522 0.104528 0"/>
      <site name="range_30" class="range_site" zaxis="-1.000000 0.000000 0"/>
      <site name="range_31" class="range_site" zaxis="-0.994522 -0.104528 0"/>
      <site name="range_32" class="range_site" zaxis="-0.978148 -0.207912 0"/>
      <site name="range_33" class="range_site" zaxis="-0.951057 -0.309017 0"/>
      <site name="range_34" class="range_site" zaxis="-0.913545 -0.406737 0"/>
      <site name="range_35" class="range_site" zaxis="-0.866025 -0.500000 0"/>
      <site name="range_36" class="range_site" zaxis="-0.809017 -0.587785 0"/>
      <site name="range_37" class="range_site" zaxis="-0.743145 -0.669131 0"/>
      <site name="range_38" class="range_site" zaxis="-0.669131 -0.743145 0"/>
      <site name="range_39" class="range_site" zaxis="-0.587785 -0.809017 0"/>
      <site name="range_40" class="range_site" zaxis="-0.500000 -0.866025 0"/>
      <site name="range_41" class="range_site" zaxis="-0.406737 -0.913545 0"/>
      <site name="range_42" class="range_site" zaxis="-0.309017 -0.951057 0"/>
      <site name="range_43" class="range_site" zaxis="-0.207912 -0.978148 0"/>
      <site name="range_44" class="range_site" zaxis="-0.104528 -0.994522 0"/>
      <site name="range_45" class="range_site" zaxis="-0.000000 -1.000000 0"/>
      <site name="range_46" class="range_site" zaxis="0.104528 -0.994522 0"/>
      <site name="range_47" class="range_site" zaxis="0.207912 -0.978148 0"/>
      <site name="range_48" class="range_site" zaxis="0.309017 -0.951057 0"/>
      <site name="range_49" class="range_site" zaxis="0.406737 -0.913545 0"/>
      <site name="range_50" class="range_site" zaxis="0.500000 -0.866025 0"/>
      <site name="range_51" class="range_site" zaxis="0.587785 -0.809017 0"/>
      <site name="range_52" class="range_site" zaxis="0.669131 -0.743145 0"/>
      <site name="range_53" class="range_site" zaxis="0.743145 -0.669131 0"/>
      <site name="range_54" class="range_site" zaxis="0.809017 -0.587785 0"/>
      <site name="range_55" class="range_site" zaxis="0.866025 -0.500000 0"/>
      <site name="range_56" class="range_site" zaxis="0.913545 -0.406737 0"/>
      <site name="range_57" class="range_site" zaxis="0.951057 -0.309017 0"/>
      <site name="range_58" class="range_site" zaxis="0.978148 -0.207912 0"/>
      <site name="range_59" class="range_site" zaxis="0.994522 -0.104528 0"/>
    </body>
  </worldbody>

  <actuator>
    <velocity name="base_vx" joint="base_x" kv="500" forcerange="-500 500" class="robot"/>
    <velocity name="base_vy" joint="base_y" kv="500" forcerange="-500 500" class="robot"/>
    <velocity name="base_wz" joint="base_yaw" kv="300" forcerange="-100 100" class="robot"/>
    <position name="left_shoulder_pitch" joint="left_shoulder_pitch" ctrlrange="-1.0 3.1" class="robot"/>
    <position name="left_shoulder_roll" joint="left_shoulder_roll" ctrlrange="-0.5 1.6" class="robot"/>
    <position name="left_elbow" joint="left_elbow" ctrlrange="0 1.6" class="robot"/>
    <position name="right_shoulder_pitch" joint="right_shoulder_pitch" ctrlrange="-1.0 3.1" class="robot"/>
    <position name="right_shoulder_roll" joint="right_shoulder_roll" ctrlrange="-1.6 0.5" class="robot"/>
    <position name="right_elbow" joint="right_elbow" ctrlrange="0 1.6" class="robot"/>
    <position name="head_pan" joint="head_pan" ctrlrange="-2.0 2.0" class="robot"/>
    <position name="head_tilt" joint="head_tilt" ctrlrange="-0.6 0.8" class="robot"/>
  </actuator>

  <sensor>
    <rangefinder name="range_00" site="range_00"/>
    <rangefinder name="range_01" site="range_01"/>
    <rangefinder name="range_02" site="range_02"/>
    <rangefinder name="range_03" site="range_03"/>
    <rangefinder name="range_04" site="range_04"/>
    <rangefinder name="range_05" site="range_05"/>
    <rangefinder name="range_06" site="range_06"/>
    <rangefinder name="range_07" site="range_07"/>
    <rangefinder name="range_08" site="range_08"/>
    <rangefinder name="range_09" site="range_09"/>
    <rangefinder name="range_10" site="range_10"/>
    <rangefinder name="range_11" site="range_11"/>
    <rangefinder name="range_12" site="range_12"/>
    <rangefinder name="range_13" site="range_13"/>
    <rangefinder name="range_14" site="range_14"/>
    <rangefinder name="range_15" site="range_15"/>
    <rangefinder name="range_16" site="range_16"/>
    <rangefinder name="range_17" site="range_17"/>
    <rangefinder name="range_18" site="range_18"/>
    <rangefinder name="range_19" site="range_19"/>
    <rangefinder name="range_20" site="range_20"/>
    <rangefinder name="range_21" site="range_21"/>
    <rangefinder name="range_22" site="range_22"/>
    <rangefinder name="range_23" site="range_23"/>
    <rangefinder name="range_24" site="range_24"/>
    <rangefinder name="range_25" site="range_25"/>
    <rangefinder name="range_26" site="range_26"/>
    <rangefinder name="range_27" site="range_27"/>
    <rangefinder name="range_28" site="range_28"/>
    <rangefinder name="range_29" site="range_29"/>
    <rangefinder name="range_30" site="range_30"/>
    <rangefinder name="range_31" site="range_31"/>
    <rangefinder name="range_32" site="range_32"/>
    <rangefinder name="range_33" site="range_33"/>
    <rangefinder name="range_34" site="range_34"/>
    <rangefinder name="range_35" site="range_35"/>
    <rangefinder name="range_36" site="range_36"/>
    <rangefinder name="range_37" site="range_37"/>
    <rangefinder name="range_38" site="range_38"/>
    <rangefinder name="range_39" site="range_39"/>
    <rangefinder name="range_40" site="range_40"/>
    <rangefinder name="range_41" site="range_41"/>
    <rangefinder name="range_42" site="range_42"/>
    <rangefinder name="range_43" site="range_43"/>
    <rangefinder name="range_44" site="range_44"/>
    <rangefinder name="range_45" site="range_45"/>
    <rangefinder name="range_46" site="range_46"/>
    <rangefinder name="range_47" site="range_47"/>
    <rangefinder name="range_48" site="range_48"/>
    <rangefinder name="range_49" site="range_49"/>
    <rangefinder name="range_50" site="range_50"/>
    <rangefinder name="range_51" site="range_51"/>
    <rangefinder name="range_52" site="range_52"/>
    <rangefinder name="range_53" site="range_53"/>
    <rangefinder name="range_54" site="range_54"/>
    <rangefinder name="range_55" site="range_55"/>
    <rangefinder name="range_56" site="range_56"/>
    <rangefinder name="range_57" site="range_57"/>
    <rangefinder name="range_58" site="range_58"/>
    <rangefinder name="range_59" site="range_59"/>
  </sensor>
</mujoco>
