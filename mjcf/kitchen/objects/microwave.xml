<!--
  simpl Franka Kitchen: microwave (door hinge, qpos 22). Source: the D4RL kitchen's
  objects (README.md §1.4). Units: m, rad, kg. Included by scene.xml.
  Goal (§1.6): microjoint = -0.75 rad (range [-2.094, 0]); negative angles swing the handle toward
  the robot (-y).
-->
<mujoco model="kitchen_microwave">
  <worldbody>
    <!-- §1.4: microroot at world (-0.85, 0.725, 1.6), yaw 0.3 rad (quat = (cos 0.15, 0, 0, sin 0.15)),
         standing on the left counter top (z 1.6). Carcass: 6 boxes of 0.5 kg in the reference, sizes
         not given. Here ONE solid box (x -0.36..0.32, y -0.18..0.22, z 0..0.4 in the microwave
         frame, just behind the door; assumption), 3 kg (static: mass irrelevant). Collision class
         microwave: solimp (0.8 0.9 0.01). -->
    <body name="microroot" childclass="kitchen" pos="-0.85 0.725 1.6" quat="0.98877108 0 0 0.14943813">
      <geom name="micro_carcass" class="kitchen_col_soft" type="box" size="0.34 0.2 0.2" pos="-0.02 0.02 0.2" mass="3"/>
      <!-- §1.4: door body at local (-0.345, -0.176, 0.192) = world (-1.128, 0.455, 1.792) (hinge
           anchor); microjoint about (0,0,1), range [-2.094, 0]; class microwave: damping 2,
           frictionloss 2, armature 0.01. -->
      <body name="microdoorroot" pos="-0.345 -0.176 0.192">
        <inertial pos="0.308846 -0.0398462 0" quat="0.522609 0.522612 0.476316 0.476319" mass="0.26" diaginertia="0.00978552 0.00687808 0.00329021"/>
        <joint name="microjoint" class="cabinet_joint" type="hinge" axis="0 0 1" range="-2.094 0"/>
        <!-- §1.4: door box half (0.259, 0.024, 0.185) at (0.259, -0.026, 0), 0.20 kg; handle and its
             two standoffs 0.02 kg each. The inertial is the reference's as it compiles (above). -->
        <geom name="micro_door" class="kitchen_col_soft" type="box" size="0.259 0.024 0.185" pos="0.259 -0.026 0" mass="0.2" rgba="0.3 0.3 0.35 1"/>
        <!-- §1.4: handle capsule r 0.02, half-length 0.13 at (0.475, -0.108, 0) (vertical), 0.02 kg -->
        <geom name="micro_handle" class="kitchen_col_soft" type="capsule" size="0.02 0.13" pos="0.475 -0.108 0" mass="0.02" rgba="0.8 0.8 0.8 1"/>
        <!-- §1.4: the standoffs, capsules r 0.02, half-length 0.03 at (0.475, -0.075, ±0.13), euler (1.57, 0, 0) -->
        <geom name="micro_standoff0" class="kitchen_col_soft" type="capsule" size="0.02 0.03" pos="0.475 -0.075 0.13"
              quat="0.70738827 0.70682518 0 0" mass="0.02" rgba="0.8 0.8 0.8 1"/>
        <geom name="micro_standoff1" class="kitchen_col_soft" type="capsule" size="0.02 0.03" pos="0.475 -0.075 -0.13"
              quat="0.70738827 0.70682518 0 0" mass="0.02" rgba="0.8 0.8 0.8 1"/>
        <!-- §1.4: microhandle_site world (-0.642, 0.492, 1.792): the handle centre; approach site. -->
        <site name="microhandle_site" pos="0.475 -0.108 0" size="0.01" group="2"/>
      </body>
    </body>
  </worldbody>
</mujoco>
