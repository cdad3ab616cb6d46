<!--
  simpl Franka Kitchen: kettle (free body, qpos 23-29 = x y z, quat w x y z). Source:
  the D4RL kitchen's objects (README.md §1.4). Units: m, rad, kg. Included by scene.xml.
  Start: on burner 2 (front left); init qpos puts the body at (-0.26940, 0.35038, 1.61945).
  Goal (§1.6): (-0.23, 0.75, 1.62), quat (0.99, 0, 0, -0.06), on burner 4 (back left).
-->
<mujoco model="kitchen_kettle">
  <worldbody>
    <!-- §1.4: kettle body at (-0.269, 0.35, 1.626) (the init keyframe overrides it), total 0.88 kg.
         Free joint `kettle_root`, no damping (declared outside the kitchen class in the reference). -->
    <body name="kettle" pos="-0.269 0.35 1.626">
      <joint name="kettle_root" type="free" damping="0" armature="0" limited="false"/>
      <!-- §1.4 collision geoms (kettle frame); class kettle: condim 4, solimp (0.8 0.9 0.01).
           The body box (contype 6) collides with everything; handle, posts and spout (contype 4)
           collide with the robot and class kitchen_col, not with the support surfaces / floor /
           walls, which only the box can rest on (see scene.xml header).
           Mass split: body box 0.8 kg (§1.4), handle 0.02, posts 0.02 each, spout 0.02 (sum 0.88). -->
      <!-- body: box half (0.122, 0.122, 0.058) at z 0.058 -->
      <geom name="kettle_body" class="kettle_col" contype="6" type="box" size="0.122 0.122 0.058" pos="0 0 0.058" mass="0.8"/>
      <!-- top handle: capsule r 0.032, half-length 0.1 at z 0.259, euler (0, 1.57, 0) (axis ~ kettle x) -->
      <geom name="kettle_handle" class="kettle_col" type="capsule" size="0.032 0.1" pos="0 0 0.259"
            quat="0.70738827 0 0.70682518 0" mass="0.02"/>
      <!-- posts: capsules r 0.023, half-length 0.06 at (±0.092, 0, 0.18) -->
      <geom name="kettle_post0" class="kettle_col" type="capsule" size="0.023 0.06" pos="0.092 0 0.18" mass="0.02"/>
      <geom name="kettle_post1" class="kettle_col" type="capsule" size="0.023 0.06" pos="-0.092 0 0.18" mass="0.02"/>
      <!-- spout: cylinder r 0.031, half-length 0.05 at (-0.126, 0, 0.07), euler (0, 2.25, 0) -->
      <geom name="kettle_spout" class="kettle_col" type="cylinder" size="0.031 0.05" pos="-0.126 0 0.07"
            quat="0.43117652 0 0.90226759 0" mass="0.02"/>
      <!-- §1.4: kettle_site at the handle, local z 0.259 (world z ~1.878 at init); approach site. -->
      <site name="kettle_site" pos="0 0 0.259" size="0.01" group="2"/>
    </body>
  </worldbody>
</mujoco>
