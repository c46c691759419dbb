<!--
  Panda push: a 7-DoF Franka-Panda-like arm pushes two 4 cm cubes across a table to two targets.
  Written for lsts_jax (docs/PANDA.md); primitives only, so it loads with mujoco and steps in MJX.

  Kinematic chain: Franka's published modified (Craig) DH parameters. Row i, (a_{i-1}, d_i,
  alpha_{i-1}), puts body link_i at (a, -d sin(alpha), d cos(alpha)) in link_{i-1}, rotated by
  alpha about x, with joint i about the new z axis:
     1: (0,       0.333,  0)       2: (0,      0,  -90)   3: (0,     0.316, 90)
     4: (0.0825,  0,      90)      5: (-0.0825, 0.384, -90)
     6: (0,       0,      90)      7: (0.088,  0,  90)    flange: (0, 0.107, 0)
  Each link is drawn as a housing along its joint axis plus a capsule to the next joint.

  Collisions: every geom has contype = conaffinity = 0, so MuJoCo makes no contact by itself;
  the <contact> pairs below are the only ones: fingers and palm vs cubes, cubes vs table, cube vs
  cube, fingertips vs table (a servo overshoot must not take the tips under a cube's edge, which
  flipped cubes away). The arm has no self-collision and its links do not touch the table: the
  controller keeps the fingertips above it. The palm sits 5 cm above the fingertips, so pushing
  at the cubes' mid-height never squeezes a cube between palm and table. Gravity compensation on
  the arm lets the position servos hold their targets without a steady-state sag, which the IK
  relies on. Servos: kp 8000 (shoulder, elbow) and 2000 (wrist, fingers), critically damped.
-->
<mujoco model="panda_push">
  <compiler angle="degree" autolimits="true" inertiafromgeom="true"/>
  <!-- 5 ms physics steps, 8 per 40 ms control step. Six Newton iterations: fewer let a cube
       squeezed between the pusher and the other cube gain energy (cubes shot off the table in
       plain-MuJoCo trials with 4), and 10 ms steps did the same at any iteration count. -->
  <option timestep="0.005" integrator="implicitfast" solver="Newton" iterations="6"
          ls_iterations="4" cone="pyramidal" jacobian="dense"/>
  <size nkey="1"/>

  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="2048"/>
  </visual>

  <default>
    <geom contype="0" conaffinity="0"/>
    <default class="link">
      <geom type="capsule" size="0.055" density="500" rgba="0.92 0.92 0.95 1"/>
      <joint damping="20" armature="0.1"/>
      <position kp="8000" dampratio="1"/>
    </default>
    <default class="wrist">
      <geom type="capsule" size="0.045" density="500" rgba="0.92 0.92 0.95 1"/>
      <joint damping="8" armature="0.1"/>
      <position kp="2000" dampratio="1"/>
    </default>
    <default class="housing">
      <geom type="capsule" size="0.06" fromto="0 0 -0.055 0 0 0.055" rgba="0.25 0.25 0.28 1"/>
    </default>
    <default class="finger">
      <geom type="capsule" size="0.01" fromto="0 0 0.045 0 0 0.095" mass="0.02" rgba="0.2 0.2 0.2 1"/>
      <joint type="slide" range="0 0.04" damping="5" armature="0.01"/>
      <position kp="2000" dampratio="1" inheritrange="1"/>
    </default>
    <default class="cube">
      <geom type="box" size="0.02 0.02 0.02" mass="0.1"/>
    </default>
  </default>

  <worldbody>
    <light pos="0.5 -0.6 1.5" dir="0 0.4 -1" directional="true"/>
    <camera name="overview" pos="1.45 -1.15 0.95" xyaxes="0.745 0.667 0 -0.316 0.353 0.881"/>
    <geom name="floor" type="plane" size="2 2 0.05" pos="0 0 -0.4" rgba="0.55 0.6 0.65 1"/>
    <!-- The table top is a plane at z = 0 for the cubes (cheap plane-box contacts); the box
         under it is only drawn. The robot base stands near the table's edge. -->
    <geom name="table" type="plane" size="0.5 0.55 0.01" pos="0.4 0 0" rgba="0.75 0.62 0.45 1"/>
    <geom name="table_body" type="box" size="0.5 0.55 0.199" pos="0.4 0 -0.2" rgba="0.6 0.48 0.33 1"/>
    <site name="target1" type="cylinder" size="0.03 0.001" pos="0.5 -0.1 0.001" rgba="0.9 0.2 0.2 0.4"/>
    <site name="target2" type="cylinder" size="0.03 0.001" pos="0.5 0.1 0.001" rgba="0.2 0.3 0.9 0.4"/>

    <body name="link0">
      <geom class="link" size="0.07" fromto="0 0 0.02 0 0 0.26"/>
      <body name="link1" pos="0 0 0.333" gravcomp="1">
        <joint name="joint1" class="link" range="-166 166"/>
        <geom class="link" fromto="0 0 -0.1 0 0 0"/>
        <geom class="housing" euler="90 0 0"/>
        <body name="link2" euler="-90 0 0" gravcomp="1">
          <joint name="joint2" class="link" range="-101 101"/>
          <geom class="housing"/>
          <geom class="link" fromto="0 0 0 0 -0.316 0"/>
          <body name="link3" pos="0 -0.316 0" euler="90 0 0" gravcomp="1">
            <joint name="joint3" class="link" range="-166 166"/>
            <geom class="link" fromto="0 0 0 0.0825 0 0"/>
            <body name="link4" pos="0.0825 0 0" euler="90 0 0" gravcomp="1">
              <joint name="joint4" class="link" range="-176 -4"/>
              <geom class="housing"/>
              <geom class="link" fromto="0 0 0 -0.0825 0.384 0"/>
              <body name="link5" pos="-0.0825 0.384 0" euler="-90 0 0" gravcomp="1">
                <joint name="joint5" class="wrist" range="-166 166"/>
                <geom class="wrist" fromto="0 0 -0.14 0 0 0"/>
                <body name="link6" euler="90 0 0" gravcomp="1">
                  <joint name="joint6" class="wrist" range="-1 215"/>
                  <geom class="housing"/>
                  <geom class="wrist" fromto="0 0 0 0.088 0 0"/>
                  <body name="link7" pos="0.088 0 0" euler="90 0 0" gravcomp="1">
                    <joint name="joint7" class="wrist" range="-166 166"/>
                    <geom class="wrist" size="0.04" fromto="0 0 -0.03 0 0 0.107"/>
                    <!-- The hand sits on the flange turned -45 degrees about its axis, as
                         Franka's does; its fingers close along the hand's y axis. -->
                    <body name="hand" pos="0 0 0.107" euler="0 0 -45" gravcomp="1">
                      <geom name="hand" type="box" size="0.025 0.1 0.02" pos="0 0 0.025"
                            rgba="0.92 0.92 0.95 1"/>
                      <geom name="palm" type="capsule" size="0.02" fromto="0 -0.06 0.025 0 0.06 0.025"
                            rgba="0.92 0.92 0.95 1"/>
                      <!-- The end effector: between the fingertips' lower ends. -->
                      <site name="ee" pos="0 0 0.095" size="0.006" rgba="1 0.8 0 1"/>
                      <body name="finger_left" pos="0 0.01 0" gravcomp="1">
                        <joint name="finger_left" class="finger" axis="0 1 0"/>
                        <geom name="finger_left" class="finger"/>
                      </body>
                      <body name="finger_right" pos="0 -0.01 0" gravcomp="1">
                        <joint name="finger_right" class="finger" axis="0 -1 0"/>
                        <geom name="finger_right" class="finger"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>

    <body name="cube1" pos="0.5 -0.1 0.02">
      <freejoint name="cube1"/>
      <geom name="cube1" class="cube" rgba="0.85 0.15 0.15 1"/>
    </body>
    <body name="cube2" pos="0.5 0.1 0.02">
      <freejoint name="cube2"/>
      <geom name="cube2" class="cube" rgba="0.15 0.25 0.85 1"/>
    </body>
  </worldbody>

  <contact>
    <pair geom1="table" geom2="cube1" friction="0.5 0.5 0.005 0.0001 0.0001"/>
    <pair geom1="table" geom2="cube2" friction="0.5 0.5 0.005 0.0001 0.0001"/>
    <pair geom1="cube1" geom2="cube2" friction="0.5 0.5 0.005 0.0001 0.0001"/>
    <pair geom1="table" geom2="finger_left" friction="0.1 0.1 0.005 0.0001 0.0001"/>
    <pair geom1="table" geom2="finger_right" friction="0.1 0.1 0.005 0.0001 0.0001"/>
    <pair geom1="finger_left" geom2="cube1" friction="0.5 0.5 0.005 0.0001 0.0001"/>
    <pair geom1="finger_right" geom2="cube1" friction="0.5 0.5 0.005 0.0001 0.0001"/>
    <pair geom1="palm" geom2="cube1" friction="0.5 0.5 0.005 0.0001 0.0001"/>
    <pair geom1="finger_left" geom2="cube2" friction="0.5 0.5 0.005 0.0001 0.0001"/>
    <pair geom1="finger_right" geom2="cube2" friction="0.5 0.5 0.005 0.0001 0.0001"/>
    <pair geom1="palm" geom2="cube2" friction="0.5 0.5 0.005 0.0001 0.0001"/>
  </contact>

  <actuator>
    <position name="joint1" joint="joint1" class="link" inheritrange="1"/>
    <position name="joint2" joint="joint2" class="link" inheritrange="1"/>
    <position name="joint3" joint="joint3" class="link" inheritrange="1"/>
    <position name="joint4" joint="joint4" class="link" inheritrange="1"/>
    <position name="joint5" joint="joint5" class="wrist" inheritrange="1"/>
    <position name="joint6" joint="joint6" class="wrist" inheritrange="1"/>
    <position name="joint7" joint="joint7" class="wrist" inheritrange="1"/>
    <position name="finger_left" joint="finger_left" class="finger"/>
    <position name="finger_right" joint="finger_right" class="finger"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 -0.3 0 -2.4 0 2.1 0.785  0.04 0.04
                            0.5 -0.1 0.02 1 0 0 0  0.5 0.1 0.02 1 0 0 0"/>
    <!-- the same end-effector x, y and orientation 0.10 m above the table (8 cm above a cube's
         centre, about FetchPush's start), found by the project's IK from home -->
    <key name="low" qpos="0 0.1827 0 -2.575 0 2.7571 0.785  0.04 0.04
                           0.5 -0.1 0.02 1 0 0 0  0.5 0.1 0.02 1 0 0 0"/>
    <!-- the same at 0.02 m, pushing height (the end effector level with a cube's centre, the
         fingertips just above the table); a reset at this start keeps the cubes clear of the
         fingers (envs/panda/core.py) -->
    <key name="push" qpos="0 0.4337 0 -2.5248 0 2.9582 0.785  0.04 0.04
                            0.5 -0.1 0.02 1 0 0 0  0.5 0.1 0.02 1 0 0 0"/>
  </keyframe>
</mujoco>
