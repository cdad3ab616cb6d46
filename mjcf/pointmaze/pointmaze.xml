<!--
  SiMPL / D4RL maze2d point mass, written for simpl from the facts of D4RL's generator
  (Farama-Foundation/D4RL `d4rl/pointmaze/maze_model.py`).
  Units: metres, seconds, kilograms, newtons. Coordinates: world = qpos + (1.2, 1.2).

  This file is a template: src/env/maze/point.rs replaces the comment WALLS below with one
  box per '#' cell of a layout (half-size 0.5 0.5 0.2 at world (row+1, col+1, 0)). Without
  walls it is still a valid model (open plane).
-->
<mujoco model="pointmaze">
  <compiler inertiafromgeom="true" angle="radian" coordinate="local"/>
  <!-- D4RL: timestep 0.01, no gravity, 20 solver iterations, Euler (implicit joint damping). -->
  <option timestep="0.01" gravity="0 0 0" iterations="20" integrator="Euler"/>
  <default>
    <!-- D4RL defaults: joint damping 1, unlimited slides. -->
    <joint damping="1" limited="false"/>
    <!-- D4RL defaults: frictionless (condim 1) contacts, density 1000 kg/m^3, margin 2 mm.
         contype 2 / conaffinity 1: walls do not collide with each other or the ground. -->
    <geom friction=".5 .1 .1" density="1000" margin="0.002" condim="1" contype="2" conaffinity="1"/>
  </default>
  <worldbody>
    <!-- Ground 0.1 m below the ball centre: a persistent frictionless contact, as in D4RL. -->
    <geom name="ground" type="plane" pos="0 0 -0.1" size="40 40 0.25" contype="1" conaffinity="0"/>
    <!--WALLS-->
    <body name="particle" pos="1.2 1.2 0">
      <!-- Sphere r = 0.1 m at density 1000: mass 4/3 pi 0.1^3 1000 = 4.18879 kg. -->
      <geom name="particle_geom" type="sphere" size="0.1" contype="1"/>
      <site name="particle_site" pos="0 0 0" size="0.2"/>
      <joint name="ball_x" type="slide" pos="0 0 0" axis="1 0 0"/>
      <joint name="ball_y" type="slide" pos="0 0 0" axis="0 1 0"/>
    </body>
  </worldbody>
  <actuator>
    <!-- Force = 100 N x action, action in [-1, 1]. -->
    <motor name="motor_x" joint="ball_x" ctrllimited="true" ctrlrange="-1 1" gear="100"/>
    <motor name="motor_y" joint="ball_y" ctrllimited="true" ctrlrange="-1 1" gear="100"/>
  </actuator>
</mujoco>
