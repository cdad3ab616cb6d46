<!--
  simpl Franka Kitchen: counters (static). Source: shared/reference/environments.md §1.4.
  Units: m. Included by scene.xml. No joints.
-->
<mujoco model="kitchen_counters">
  <worldbody>
    <!-- §1.4: `counters` at world (-0.1, 0.75, 0) (= the `desk` frame all kitchen parts hang from). -->
    <body name="counters" childclass="kitchen" pos="-0.1 0.75 0">
      <!-- §1.4: left block half (0.46, 1.07, 0.777) at local (-0.86, -0.5, 0.78);
           top slab half (0.463, 1.08, 0.03) at z 1.57 (top surface z 1.6, the microwave stands on it). -->
      <geom name="counter_left"    class="kitchen_col" type="box" size="0.46 1.07 0.777" pos="-0.86 -0.5 0.78"/>
      <geom name="counter_lefttop" class="kitchen_col" type="box" size="0.463 1.08 0.03" pos="-0.86 -0.5 1.57" rgba="0.6 0.55 0.5 1"/>
      <!-- §1.4: sink block half (0.304, 0.606, 0.71) at local (0.907, -0.045, 0.71) (top z 1.42). -->
      <geom name="counter_sink"    class="kitchen_col" type="box" size="0.304 0.606 0.71" pos="0.907 -0.045 0.71"/>
      <!-- §1.4 mentions sink rim boxes and faucet capsules/cylinders without sizes. Assumed here: a
           rim 0.08 m thick up to z 1.6 around the sink block, and a faucet (vertical capsule plus a
           spout capsule) at the back. -->
      <geom name="sink_rim_front" class="kitchen_col" type="box" size="0.304 0.04 0.09" pos="0.907 -0.611 1.51"/>
      <geom name="sink_rim_back"  class="kitchen_col" type="box" size="0.304 0.04 0.09" pos="0.907 0.521 1.51"/>
      <geom name="sink_rim_left"  class="kitchen_col" type="box" size="0.04 0.526 0.09" pos="0.643 -0.045 1.51"/>
      <geom name="sink_rim_right" class="kitchen_col" type="box" size="0.04 0.526 0.09" pos="1.171 -0.045 1.51"/>
      <geom name="faucet_riser"   class="kitchen_col" type="capsule" size="0.02" fromto="0.907 0.45 1.6  0.907 0.45 1.85"/>
      <geom name="faucet_spout"   class="kitchen_col" type="capsule" size="0.015" fromto="0.907 0.45 1.85  0.907 0.3 1.85"/>
    </body>
  </worldbody>
</mujoco>
