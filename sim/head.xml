<!-- nod's simulated pan-tilt-roll head: three XM430-class servos in a yaw → pitch → roll chain
     carrying a 0.8 kg head. Angles follow nod's convention: pitch about +y (positive = chin
     down), yaw about -z (positive = turn to the robot's right), roll about +x (positive =
     right ear down).
     Servo-like joint figures (armature, damping, friction) are MuJoCo Menagerie's for the XM430
     (ROBOTIS OP3); the position loop itself lives in the simulated servo firmware, which drives
     the `motor` actuators with torque limited to the servo's stall torque. -->
<mujoco model="nod-head">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>

  <visual>
    <global offwidth="1280" offheight="720"/>
    <quality shadowsize="2048"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.55 0.55 0.55"/>
  </visual>

  <default>
    <joint armature="0.045" damping="1.084" frictionloss="0.03"/>
    <motor ctrlrange="-4.1 4.1"/>
    <geom contype="0" conaffinity="0"/>
    <default class="servo">
      <geom type="box" size="0.0142 0.017 0.0173" rgba="0.12 0.12 0.13 1" mass="0.082"/>
    </default>
    <default class="bracket">
      <geom type="box" rgba="0.75 0.76 0.78 1" mass="0.03"/>
    </default>
  </default>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.42 0.48 0.56" rgb2="0.08 0.09 0.11"
             width="256" height="256"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.83 0.85" rgb2="0.74 0.75 0.77"
             width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="8 8"/>
    <material name="shell" rgba="0.93 0.93 0.90 1" specular="0.3" shininess="0.4"/>
    <material name="face" rgba="0.10 0.11 0.13 1"/>
    <material name="eye" rgba="0.35 0.85 1.0 1" emission="0.6"/>
  </asset>

  <worldbody>
    <light name="key" pos="0.6 -0.6 1.2" dir="-0.5 0.5 -1" diffuse="0.5 0.5 0.5"/>
    <geom name="floor" type="plane" size="1 1 0.01" material="floor"/>
    <geom name="pedestal" type="cylinder" pos="0 0 0.15" size="0.05 0.15" rgba="0.3 0.32 0.36 1"/>

    <!-- Camera in front of the face (the face looks along +x), a little to its left and above. -->
    <camera name="front" pos="0.62 0.24 0.56" xyaxes="-0.361 0.933 0 -0.125 -0.048 0.991" fovy="30"/>

    <body name="yaw_link" pos="0 0 0.3">
      <joint name="yaw" type="hinge" axis="0 0 -1" range="-1.75 1.75"/>
      <geom class="servo" name="yaw_servo" pos="0 0 0.017"/>
      <geom class="bracket" name="yaw_bracket" pos="0 0 0.04" size="0.02 0.03 0.006"/>

      <body name="pitch_link" pos="0 0 0.06">
        <joint name="pitch" type="hinge" axis="0 1 0" range="-0.8 0.8"/>
        <geom class="servo" name="pitch_servo" euler="1.5708 0 0"/>
        <geom class="bracket" name="pitch_bracket" pos="0 0 0.03" size="0.018 0.022 0.006"/>

        <body name="roll_link" pos="0 0 0.05">
          <joint name="roll" type="hinge" axis="1 0 0" range="-0.6 0.6"/>
          <geom class="servo" name="roll_servo" euler="0 1.5708 0"/>

          <!-- The head: 0.8 kg shell, centre of mass 7 cm above the roll axis, slightly forward. -->
          <body name="head" pos="0.01 0 0.07">
            <geom name="skull" type="ellipsoid" size="0.085 0.095 0.08" material="shell" mass="0.8"/>
            <geom name="face" type="ellipsoid" pos="0.05 0 0.005" size="0.04 0.075 0.052"
                  material="face" mass="0"/>
            <geom name="eye_left" type="sphere" pos="0.086 0.03 0.015" size="0.013" material="eye" mass="0"/>
            <geom name="eye_right" type="sphere" pos="0.086 -0.03 0.015" size="0.013" material="eye" mass="0"/>
            <geom name="ear_left" type="cylinder" pos="0 0.095 0.01" euler="1.5708 0 0"
                  size="0.025 0.008" rgba="0.9 0.45 0.2 1" mass="0"/>
            <geom name="ear_right" type="cylinder" pos="0 -0.095 0.01" euler="1.5708 0 0"
                  size="0.025 0.008" rgba="0.9 0.45 0.2 1" mass="0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="yaw" joint="yaw"/>
    <motor name="pitch" joint="pitch"/>
    <motor name="roll" joint="roll"/>
  </actuator>
</mujoco>
