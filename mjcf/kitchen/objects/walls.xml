<!--
  simpl Franka Kitchen: walls (static). Source: shared/reference/environments.md §1.4.
  Units: m, rad. Included by scene.xml. No joints.
  §1.4 gives the two boxes of each wall but not where the second (thicker, 0.29 m tall) box sits;
  it is assumed to continue the wall upward (local z 0.6 + 0.145 = 0.745), behind the hood.
-->
<mujoco model="kitchen_walls">
  <worldbody>
    <!-- §1.4: back wall `wallroot` at world (-0.041, 1.334, 1.587): boxes half (1.26, 0.07, 0.6)
         (world y 1.264..1.404, z 0.987..2.187) and (1.26, 0.08, 0.145). -->
    <body name="wallroot" childclass="kitchen" pos="-0.041 1.334 1.587">
      <geom name="wall_back"      class="kitchen_col" type="box" size="1.26 0.07 0.6"   rgba="0.85 0.85 0.8 1"/>
      <geom name="wall_back_top"  class="kitchen_col" type="box" size="1.26 0.08 0.145" pos="0 0 0.745" rgba="0.85 0.85 0.8 1"/>
    </body>
    <!-- §1.4: side wall `wall2` at world (-1.405, 0.204, 1.587), yaw 1.57 (quat = (cos 0.785, 0, 0,
         sin 0.785)): boxes half (1.079, 0.07, 0.6) and (1.079, 0.08, 0.145). -->
    <body name="wall2" childclass="kitchen" pos="-1.405 0.204 1.587" quat="0.70738827 0 0 0.70682518">
      <geom name="wall_side"     class="kitchen_col" type="box" size="1.079 0.07 0.6"   rgba="0.85 0.85 0.8 1"/>
      <geom name="wall_side_top" class="kitchen_col" type="box" size="1.079 0.08 0.145" pos="0 0 0.745" rgba="0.85 0.85 0.8 1"/>
    </body>
  </worldbody>
</mujoco>
