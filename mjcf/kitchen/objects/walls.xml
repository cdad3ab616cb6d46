<!--
  simpl Franka Kitchen: walls (static, VISUAL ONLY). Source: the D4RL kitchen's objects (README.md §1.4).
  Units: m, rad. Included by scene.xml. No joints, no body: visual geoms of the world body (a
  static body holding only massless visual geoms fails MuJoCo 2.2.2's save/reload round trip,
  mujoco-testxml: "body mass is too small"; world-body geoms that cannot collide add no
  broad-phase pairs).

  §1.4: back wall `wallroot` at world (-0.041, 1.334, 1.587), boxes half (1.26, 0.07, 0.6) and
  (1.26, 0.08, 0.145); side wall `wall2` at world (-1.405, 0.204, 1.587), yaw 1.57, boxes half
  (1.079, 0.07, 0.6) and (1.079, 0.08, 0.145). The position of the second (0.29 m tall) box is not
  given; it is taken to continue the wall upward (z 1.587 + 0.6 + 0.145 = 2.332).
  So the back wall covers world y 1.264..1.404, z 0.987..2.477, the side wall x -1.475..-1.335.

  Why visual only: both walls are beyond the arm's reach (measured over 200k random joint
  configurations: no arm collision geom gets further than 1.02 m from joint 2 at (0, 0, 2.133),
  i.e. y <= 1.01 and |x| <= 1.01), and a kettle held by the arm stays below y ~1.16 < 1.264 and at
  x > -1.2. In MuJoCo 2.2.2 even never-touching static boxes cost broad-phase work every step
  (static-static body pairs are not pruned), so they carry no collision (class kitchen_visual).
-->
<mujoco model="kitchen_walls">
  <worldbody>
    <!-- back wall, both boxes as one visual box: x -1.301..1.219, y 1.264..1.404, z 0.987..2.477 -->
    <geom name="wall_back" class="kitchen_visual" type="box" size="1.26 0.07 0.745" pos="-0.041 1.334 1.732" rgba="0.85 0.85 0.8 1"/>
    <!-- side wall (yaw 1.57: quat (cos 0.785, 0, 0, sin 0.785)), same z band -->
    <geom name="wall_side" class="kitchen_visual" type="box" size="1.079 0.07 0.745" pos="-1.405 0.204 1.732"
          quat="0.70738827 0 0 0.70682518" rgba="0.85 0.85 0.8 1"/>
  </worldbody>
</mujoco>
