<!--
  simpl Franka Kitchen: counters (static). Source: the D4RL kitchen's objects (README.md §1.4).
  Units: m. Included by scene.xml. No joints.

  §1.4 gives: `counters` at world (-0.1, 0.75, 0) (= the `desk` frame); left block half
  (0.46, 1.07, 0.777) at local (-0.86, -0.5, 0.78) with a top slab half (0.463, 1.08, 0.03) at z 1.57
  (world: x -1.423..-0.497, y -0.83..1.33, top surface z 1.6, where the microwave stands); sink block
  half (0.304, 0.606, 0.71) at local (0.907, -0.045, 0.71) (world x 0.503..1.111, y 0.099..1.311,
  top z 1.42), plus sink rim boxes and faucet capsules/cylinders (sizes not given).

  Written as exposed faces, one compact static body per tile (speed, see scene.xml header):
    left top slab: tiled 2 (x) x 3 (y), class kitchen_support (robot + kettle body box); the two
      tiles next to the oven (x -0.96..-0.497, y -0.83..0.61) reach down to z 1.2 and so also form
      the left block's +x face in front of the oven (the rest of the block is hidden under the
      slab / beside the oven / beyond reach);
    sink: front face, left rim up to z 1.6, basin floor (sizes assumed), one body each.
  `counters` is not written as a body (a static frame without geoms; flattened for speed like
  ovenroot, see oven.xml): the positions below are world = the §1.4 local value (quoted in the
  comments) + (-0.1, 0.75, 0).
-->
<mujoco model="kitchen_counters">
  <worldbody>
      <!-- left top slab tiled 2 (x) x 3 (y): half (0.2315, 0.36, 0.03) at local x -1.0915 / -0.6285,
           y -1.22 / -0.5 / 0.22, z 1.57 (world x -1.423..-0.96..-0.497, y -0.83..-0.11..0.61..1.33).
           Tiles 1 and 3 (next to the oven) are solid down to z 1.2: half z 0.2 at z 1.4, same top.
           Their +x face (x -0.497, z 1.2..1.6) replaces the former separate skin of the left block's
           +x face in front of the oven (body counter_side: x -0.55..-0.5, y -0.82..0.113, z 1.2..1.54,
           robot only). Why (speed, MuJoCo 2.2.2, measured; see oven.xml for the mechanism): the thin
           tiles' bounding spheres bulged 0.40 m above the counter and the skin's (radius 0.50) 0.33 m
           above it, next to the arm's working area: 7.7 capsule-box (+1.1 finger box-box) narrow-phase
           calls per mj_step in the benchmark loop, never a contact; the thick tiles have their centres low and one
           body fewer. Alone: 389.3k -> 356.1k instructions per mj_step (callgrind, `simpl profile
           --env kitchen --steps 100`).
           DEVIATION (geometry, 3 mm): the block's +x face is now flush with the slab edge (x -0.497
           instead of -0.5), reaches y -0.83 instead of -0.82, and the kettle body box collides with
           it too (was robot only). With the unchanged oven this alone left the Env rollouts (3 x 1000
           random-action steps) identical to 1.3e-15 (round-off in a contact with tile 1/3), and first
           changed the bench's 3000-step bare loop at step 2589 (an arm contact with that face). -->
      <body name="counter_top0" childclass="kitchen" pos="-1.1915 -0.47 1.57"><geom name="counter_top0" class="kitchen_support" type="box" size="0.2315 0.36 0.03" rgba="0.6 0.55 0.5 1"/></body>
      <body name="counter_top1" childclass="kitchen" pos="-0.7285 -0.47 1.4"><geom name="counter_top1" class="kitchen_support" type="box" size="0.2315 0.36 0.2" rgba="0.6 0.55 0.5 1"/></body>
      <body name="counter_top2" childclass="kitchen" pos="-1.1915 0.25 1.57"><geom name="counter_top2" class="kitchen_support" type="box" size="0.2315 0.36 0.03" rgba="0.6 0.55 0.5 1"/></body>
      <body name="counter_top3" childclass="kitchen" pos="-0.7285 0.25 1.4"><geom name="counter_top3" class="kitchen_support" type="box" size="0.2315 0.36 0.2" rgba="0.6 0.55 0.5 1"/></body>
      <body name="counter_top4" childclass="kitchen" pos="-1.1915 0.97 1.57"><geom name="counter_top4" class="kitchen_support" type="box" size="0.2315 0.36 0.03" rgba="0.6 0.55 0.5 1"/></body>
      <body name="counter_top5" childclass="kitchen" pos="-0.7285 0.97 1.57"><geom name="counter_top5" class="kitchen_support" type="box" size="0.2315 0.36 0.03" rgba="0.6 0.55 0.5 1"/></body>

      <!-- sink (assumed layout inside the §1.4 sink block footprint; world x 0.503..1.111,
           y 0.099..1.311): front face + front rim (z 1.2..1.6), left rim up to z 1.6, basin floor at
           the block top (z 1.42). The right and back rims and the faucet are beyond the arm's reach
           (> 1.02 m from joint 2) and are left out. -->
      <!-- One static body per sink box (world = the block origin (0.807, 0.705, 0) + the box offset), like the
           tiles: MuJoCo 2.2.2 builds a body's broad-phase box around all its geoms, and the three boxes
           in one body (the basin alone has a 0.63 m bounding radius) paired the sink with the kettle
           and the arm base every step (measured -1.4k instructions per mj_step split, trajectories bit-identical). -->
      <body name="sink_front" childclass="kitchen" pos="0.807 0.139 1.4"><geom name="sink_front" class="kitchen_col" type="box" size="0.304 0.04 0.2"/></body>
      <body name="sink_rim_left" childclass="kitchen" pos="0.543 0.745 1.51"><geom name="sink_rim_left" class="kitchen_col" type="box" size="0.04 0.566 0.09"/></body>
      <body name="sink_basin" childclass="kitchen" pos="0.847 0.745 1.395"><geom name="sink_basin" class="kitchen_col" type="box" size="0.264 0.566 0.025"/></body>
    
  </worldbody>
</mujoco>
