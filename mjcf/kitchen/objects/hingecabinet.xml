<!--
  simpl Franka Kitchen: hinge cabinet (two doors, qpos 20 left, 21 right). Source:
  the D4RL kitchen's objects (README.md §1.4). Units: m, rad, kg. Included by scene.xml.
  Goal (§1.6, "hinge cabinet"): the RIGHT door rightdoorhinge = 1.45 rad (range [0, 1.57]),
  left door stays 0. A positive right-door angle swings its handle toward the robot (-y).
-->
<mujoco model="kitchen_hingecabinet">
  <worldbody>
    <!-- §1.4: hingecab root at world (-0.604, 1.03, 2.6). Static carcass: 9 boxes in the reference
         (sizes not given). Here ONE solid box filling the carcass volume behind the doors (world
         x -1.004..-0.204, y 0.73..1.25, z 2.405..2.795; assumption), as for the slide cabinet.
         Collision class hingecabinet: solimp (0.8 0.9 0.01). -->
    <body name="hingecab" childclass="kitchen" pos="-0.604 1.03 2.6">
      <geom name="hinge_carcass" class="kitchen_col_soft" type="box" size="0.4 0.26 0.195" pos="0 -0.04 0"/>

      <!-- §1.4: left door at local (-0.38, -0.32, 0) = world (-0.984, 0.710, 2.600) (hinge anchor),
           leftdoorhinge about (0,0,1), range [-1.57, 0]; class hingecabinet: damping 2, frictionloss 2,
           armature 0.01. Door 0.34 kg (panel 0.2, handle 0.1, standoffs 0.02 each); the inertials are
           the reference's as it compiles. -->
      <body name="hingeleftdoor" pos="-0.38 -0.32 0">
        <inertial pos="0.232588 -0.0536471 0" quat="0.804421 2.95203e-05 1.70369e-05 0.59406" mass="0.34" diaginertia="0.00796985 0.00472598 0.00460893"/>
        <joint name="leftdoorhinge" class="cabinet_joint" type="hinge" axis="0 0 1" range="-1.57 0"/>
        <!-- §1.4: door box half (0.193, 0.03, 0.2) at (+0.184, -0.015, 0) -->
        <geom name="hinge_leftdoor" class="kitchen_col_soft" type="box" size="0.193 0.03 0.2" pos="0.184 -0.015 0" mass="0.2" rgba="0.55 0.6 0.65 1"/>
        <!-- §1.4: handle cylinder r 0.022, half-length 0.16 at (+0.302, -0.128, 0), vertical -->
        <geom name="hinge_lefthandle" class="kitchen_col_soft" type="cylinder" size="0.022 0.16" pos="0.302 -0.128 0" mass="0.1" rgba="0.8 0.8 0.8 1"/>
        <!-- §1.4: 2 standoff cylinders per handle, r 0.019, half-length 0.053 at (±0.302, -0.061, ±0.114),
             euler (1.57, 0, 0) -->
        <geom name="hinge_leftstandoff0" class="kitchen_col_soft" type="cylinder" size="0.019 0.053" pos="0.302 -0.061 0.114"
              quat="0.70738827 0.70682518 0 0" mass="0.02" rgba="0.8 0.8 0.8 1"/>
        <geom name="hinge_leftstandoff1" class="kitchen_col_soft" type="cylinder" size="0.019 0.053" pos="0.302 -0.061 -0.114"
              quat="0.70738827 0.70682518 0 0" mass="0.02" rgba="0.8 0.8 0.8 1"/>
        <!-- §1.4: hinge_site1 world (-0.682, 0.582, 2.6) -->
        <site name="hinge_site1" pos="0.302 -0.128 0" size="0.01" group="2"/>
      </body>

      <!-- §1.4: right door at local (+0.38, -0.32, 0) = world (-0.224, 0.710, 2.600),
           rightdoorhinge about (0,0,1), range [0, 1.57]. -->
      <body name="hingerightdoor" pos="0.38 -0.32 0">
        <inertial pos="-0.233176 -0.0536471 0" quat="0.594179 -1.38355e-05 -2.51838e-05 0.804333" mass="0.34" diaginertia="0.00794783 0.00472865 0.00458958"/>
        <joint name="rightdoorhinge" class="cabinet_joint" type="hinge" axis="0 0 1" range="0 1.57"/>
        <geom name="hinge_rightdoor" class="kitchen_col_soft" type="box" size="0.193 0.03 0.2" pos="-0.184 -0.015 0" mass="0.2" rgba="0.55 0.6 0.65 1"/>
        <geom name="hinge_righthandle" class="kitchen_col_soft" type="cylinder" size="0.022 0.16" pos="-0.302 -0.128 0" mass="0.1" rgba="0.8 0.8 0.8 1"/>
        <geom name="hinge_rightstandoff0" class="kitchen_col_soft" type="cylinder" size="0.019 0.053" pos="-0.302 -0.061 0.114"
              quat="0.70738827 0.70682518 0 0" mass="0.02" rgba="0.8 0.8 0.8 1"/>
        <geom name="hinge_rightstandoff1" class="kitchen_col_soft" type="cylinder" size="0.019 0.053" pos="-0.302 -0.061 -0.114"
              quat="0.70738827 0.70682518 0 0" mass="0.02" rgba="0.8 0.8 0.8 1"/>
        <!-- §1.4: hinge_site2 (right door handle) world (-0.526, 0.582, 2.6); approach site. -->
        <site name="hinge_site2" pos="-0.302 -0.128 0" size="0.01" group="2"/>
      </body>
    </body>
  </worldbody>
</mujoco>
