<!--
  D4RL antmaze ant, written for simpl from the facts of D4RL's ant.xml and maze_env.py
  (Farama-Foundation/D4RL `d4rl/locomotion/assets/ant.xml`, `maze_env.py`). Units: metres, seconds, kilograms,
  newton-metres; joint ranges in degrees (compiler angle="degree", as D4RL).

  Template: src/env/maze/ant.rs replaces the comment WALLS below with one box of half-size
  (2, 2, 1) per '#' cell, centred at (4 col - 4 col_R, 4 row - 4 row_R, 1), so that the start
  cell R sits at the origin (columns -> x, rows -> y, as D4RL).
-->
<mujoco model="antmaze">
  <compiler angle="degree" coordinate="local" inertiafromgeom="true"/>
  <!-- D4RL: 0.02 s RK4 steps; the env repeats each action for 5 of them (0.1 s). -->
  <option timestep="0.02" integrator="RK4"/>
  <size nconmax="200" njmax="600"/>
  <default>
    <!-- D4RL defaults: limited joints, armature 1, damping 1. -->
    <joint limited="true" armature="1" damping="1"/>
    <!-- condim 3, conaffinity 0 (legs never collide with each other), density 5 kg/m^3. -->
    <geom condim="3" conaffinity="0" margin="0.01" friction="1 0.5 0.5" solref=".02 1" solimp=".8 .8 .01" density="5.0" rgba="0.8 0.6 0.4 1"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" pos="0 0 0" size="40 40 40" conaffinity="1" condim="3" rgba="0.8 0.9 0.8 1"/>
    <!--WALLS-->
    <body name="torso" pos="0 0 0.75">
      <!-- Sphere r 0.25 at density 5: 0.327 kg. -->
      <geom name="torso_geom" type="sphere" pos="0 0 0" size="0.25"/>
      <joint name="root" type="free" pos="0 0 0" limited="false" armature="0" damping="0" margin="0.01"/>
      <body name="front_left_leg" pos="0 0 0">
        <geom name="aux_1_geom" type="capsule" fromto="0 0 0 0.2 0.2 0" size="0.08"/>
        <body name="aux_1" pos="0.2 0.2 0">
          <joint name="hip_1" type="hinge" pos="0 0 0" axis="0 0 1" range="-30 30"/>
          <geom name="left_leg_geom" type="capsule" fromto="0 0 0 0.2 0.2 0" size="0.08"/>
          <body pos="0.2 0.2 0">
            <joint name="ankle_1" type="hinge" pos="0 0 0" axis="-1 1 0" range="30 70"/>
            <geom name="left_ankle_geom" type="capsule" fromto="0 0 0 0.4 0.4 0" size="0.08"/>
          </body>
        </body>
      </body>
      <body name="front_right_leg" pos="0 0 0">
        <geom name="aux_2_geom" type="capsule" fromto="0 0 0 -0.2 0.2 0" size="0.08"/>
        <body name="aux_2" pos="-0.2 0.2 0">
          <joint name="hip_2" type="hinge" pos="0 0 0" axis="0 0 1" range="-30 30"/>
          <geom name="right_leg_geom" type="capsule" fromto="0 0 0 -0.2 0.2 0" size="0.08"/>
          <body pos="-0.2 0.2 0">
            <joint name="ankle_2" type="hinge" pos="0 0 0" axis="1 1 0" range="-70 -30"/>
            <geom name="right_ankle_geom" type="capsule" fromto="0 0 0 -0.4 0.4 0" size="0.08"/>
          </body>
        </body>
      </body>
      <body name="back_leg" pos="0 0 0">
        <geom name="aux_3_geom" type="capsule" fromto="0 0 0 -0.2 -0.2 0" size="0.08"/>
        <body name="aux_3" pos="-0.2 -0.2 0">
          <joint name="hip_3" type="hinge" pos="0 0 0" axis="0 0 1" range="-30 30"/>
          <geom name="back_leg_geom" type="capsule" fromto="0 0 0 -0.2 -0.2 0" size="0.08"/>
          <body pos="-0.2 -0.2 0">
            <joint name="ankle_3" type="hinge" pos="0 0 0" axis="-1 1 0" range="-70 -30"/>
            <geom name="third_ankle_geom" type="capsule" fromto="0 0 0 -0.4 -0.4 0" size="0.08"/>
          </body>
        </body>
      </body>
      <body name="right_back_leg" pos="0 0 0">
        <geom name="aux_4_geom" type="capsule" fromto="0 0 0 0.2 -0.2 0" size="0.08"/>
        <body name="aux_4" pos="0.2 -0.2 0">
          <joint name="hip_4" type="hinge" pos="0 0 0" axis="0 0 1" range="-30 30"/>
          <geom name="rightback_leg_geom" type="capsule" fromto="0 0 0 0.2 -0.2 0" size="0.08"/>
          <body pos="0.2 -0.2 0">
            <joint name="ankle_4" type="hinge" pos="0 0 0" axis="1 1 0" range="30 70"/>
            <geom name="fourth_ankle_geom" type="capsule" fromto="0 0 0 0.4 -0.4 0" size="0.08"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <!-- D4RL order; gear 1 and ctrl +-30: torques of +-30 N m (the env scales actions in [-1, 1] by 30). -->
    <motor name="hip_4" joint="hip_4" ctrllimited="true" ctrlrange="-30 30" gear="1"/>
    <motor name="ankle_4" joint="ankle_4" ctrllimited="true" ctrlrange="-30 30" gear="1"/>
    <motor name="hip_1" joint="hip_1" ctrllimited="true" ctrlrange="-30 30" gear="1"/>
    <motor name="ankle_1" joint="ankle_1" ctrllimited="true" ctrlrange="-30 30" gear="1"/>
    <motor name="hip_2" joint="hip_2" ctrllimited="true" ctrlrange="-30 30" gear="1"/>
    <motor name="ankle_2" joint="ankle_2" ctrllimited="true" ctrlrange="-30 30" gear="1"/>
    <motor name="hip_3" joint="hip_3" ctrllimited="true" ctrlrange="-30 30" gear="1"/>
    <motor name="ankle_3" joint="ankle_3" ctrllimited="true" ctrlrange="-30 30" gear="1"/>
  </actuator>
</mujoco>
