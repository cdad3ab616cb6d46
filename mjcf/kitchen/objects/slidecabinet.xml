<!--
  simpl Franka Kitchen: slide cabinet (one sliding door, qpos 19). Source:
  the D4RL kitchen's objects (README.md §1.4). Units: m, kg. Included by scene.xml.
  Goal (§1.6): slidedoor_joint = 0.37 m, inside the range [0, 0.44].
-->
<mujoco model="kitchen_slidecabinet">
  <worldbody>
    <!-- §1.4: slide cabinet root `slide` at world (0.3, 1.05, 2.6). Static carcass: 5 boxes in the
         reference (sizes not given). Here ONE solid box filling the carcass volume behind the door
         plane (world x -0.15..0.75, y 0.745..1.25, z 2.405..2.795; assumption sized to the door and
         the wall): the arm never needs to enter the cabinet, and one geom instead of five cuts the
         collision work (MuJoCo 2.2.2 tests every overlapping body pair geom by geom). -->
    <body name="slide" childclass="kitchen" pos="0.3 1.05 2.6">
      <geom name="slide_carcass" class="kitchen_col" type="box" size="0.45 0.2525 0.195" pos="0 -0.0525 0"/>
      <!-- §1.4: door `slidelink` at local (-0.225, -0.32, 0) = world (0.075, 0.730, 2.600) (joint anchor);
           slidedoor_joint slide along (1,0,0), range [0, 0.44] m; class slidecabinet: damping 2,
           frictionloss 2, armature 0.01. Door 0.34 kg (panel 0.2, handle 0.1, standoffs 0.02 each); the
           inertial is the reference's as it compiles. -->
      <body name="slidelink" pos="-0.225 -0.32 0">
        <inertial pos="-0.0753529 -0.055 0" quat="0.440979 0.440984 0.552751 0.552753" mass="0.34" diaginertia="0.0103416 0.00696658 0.00442725"/>
        <joint name="slidedoor_joint" class="cabinet_joint" type="slide" axis="1 0 0" range="0 0.44"/>
        <!-- §1.4: door box half (0.225, 0.03, 0.195) at (0, -0.02, 0) -->
        <geom name="slide_door" class="kitchen_col" type="box" size="0.225 0.03 0.195" pos="0 -0.02 0" mass="0.2" rgba="0.55 0.6 0.65 1"/>
        <!-- §1.4: handle cylinder r 0.022, half-length 0.159 at (-0.183, -0.123, 0) (vertical) -->
        <geom name="slide_handle" class="kitchen_col" type="cylinder" size="0.022 0.159" pos="-0.183 -0.123 0" mass="0.1" rgba="0.8 0.8 0.8 1"/>
        <!-- §1.4: 2 standoff cylinders r 0.019, half-length 0.053 at (-0.183, -0.06, ±0.114), euler
             (1.57, 0, 0), joining the handle to the door -->
        <geom name="slide_standoff0" class="kitchen_col" type="cylinder" size="0.019 0.053" pos="-0.183 -0.06 0.114"
              quat="0.70738827 0.70682518 0 0" mass="0.02" rgba="0.8 0.8 0.8 1"/>
        <geom name="slide_standoff1" class="kitchen_col" type="cylinder" size="0.019 0.053" pos="-0.183 -0.06 -0.114"
              quat="0.70738827 0.70682518 0 0" mass="0.02" rgba="0.8 0.8 0.8 1"/>
        <!-- §1.4: slide_site world (-0.108, 0.607, 2.6): the handle centre; approach site. -->
        <site name="slide_site" pos="-0.183 -0.123 0" size="0.01" group="2"/>
      </body>
    </body>
  </worldbody>
</mujoco>
