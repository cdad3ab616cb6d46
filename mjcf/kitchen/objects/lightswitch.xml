<!--
  simpl Franka Kitchen: light switch (hinge, qpos 17) coupled 14:1 to the light slide (qpos 18).
  Source: the D4RL kitchen's objects (README.md §1.4). Units: m, rad, kg. Included by scene.xml.
  The switch lever sits on the hood's front face (y 0.675); turning it to -0.69 rad (the goal)
  swings the lever tip toward -x (the robot's left).
-->
<mujoco model="kitchen_lightswitch">
  <worldbody>
    <!-- §1.4: lightswitch_joint anchor world (-0.400, 0.691, 2.280), axis (0,0,1), range [-0.7, 0],
         frictionloss 1 (oven class otherwise: damping 2, armature 0.001). The body frame is taken at
         the anchor, unrotated (consistent with light_site's world offset (0.031, -0.075, 0)).
         §1.4 explicit inertial: 0.1 kg at (-0.0046, 0.35, 0.0131), diag 0.001 (the centre of mass
         0.35 m off the axis, as the reference has it). -->
    <body name="lightswitchroot" childclass="kitchen" pos="-0.4 0.691 2.28">
      <inertial pos="-0.0046 0.35 0.0131" quat="1 0 0 0" mass="0.1" diaginertia="0.001 0.001 0.001"/>
      <joint name="lightswitch_joint" class="oven_joint" type="hinge" axis="0 0 1" range="-0.7 0" frictionloss="1"/>
      <!-- §1.4: capsule r 0.021, half-length 0.03 at (0.0263, -0.065, 0), euler (-1.57, -0.4, 0)
           (quat below): a horizontal lever along (-0.389, 0.921, 0). -->
      <geom name="lightswitch_lever" class="kitchen_col" type="capsule" size="0.021 0.03" pos="0.0263 -0.065 0"
            quat="0.6932876 -0.69273574 -0.14053635 0.14042449" rgba="0.3 0.3 0.3 1"/>
      <!-- §1.4: light_site world (-0.369, 0.616, 2.28). -->
      <site name="light_site" pos="0.031 -0.075 0" size="0.01" group="2"/>
    </body>
    <!-- §1.4: light_joint (lightblock_hinge body) anchor world (-0.004, 0.638, 2.194), slide axis
         (0,0,-1), range [-0.05, 0] m, frictionloss 1; 0.01 kg, visual box only. The box size is not
         given; a 0.16 x 0.02 x 0.02 m bar is used. §1.4 explicit inertial as the switch's (only the
         mass matters for a slide).
         DEVIATION: limited="false" (range kept as data): the switch limit [-0.7, 0] and the 14:1
         equality already hold the light inside [-0.05, 0] (0.7 / 14), and the redundant limit was an
         always-active constraint row at rest (see the burners in oven.xml). -->
    <body name="lightblock_hinge" childclass="kitchen" pos="-0.004 0.638 2.194">
      <inertial pos="-0.0046 0.35 0.0131" quat="1 0 0 0" mass="0.01" diaginertia="0.001 0.001 0.001"/>
      <joint name="light_joint" class="oven_joint" type="slide" axis="0 0 -1" range="-0.05 0" limited="false" frictionloss="1"/>
      <geom name="light_block" class="kitchen_visual" type="box" size="0.08 0.01 0.01" rgba="1 0.9 0.5 1"/>
    </body>
  </worldbody>
  <!-- §1.4: switch = 14 x light (-0.7 rad <-> -0.05 m); default solref/solimp. -->
  <equality>
    <joint name="lightswitch_light" joint1="lightswitch_joint" joint2="light_joint" polycoef="0 14 0 0 0"/>
  </equality>
</mujoco>
