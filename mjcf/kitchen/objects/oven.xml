<!--
  simpl Franka Kitchen: oven (4 knobs coupled to 4 burner slides) and range hood.
  Source: the D4RL kitchen's objects (README.md §1.4) (frames, sizes, masses, joint table, equalities).
  Units: m, rad, kg. Included by scene.xml (uses its kitchen classes). Joint order here gives
  qpos 9..16: knob_Joint_1, burner_Joint_1, knob_Joint_2, burner_Joint_2, ..., burner_Joint_4.

  Knob/burner mapping (§1.4): the robot looks along +y, x < 0 is its left.
    knob 1: lower row (z 2.226), right column (x -0.133) -> burner 1 front right (0.221, 0.339)
    knob 2: lower row, left column (x -0.256)            -> burner 2 front left  (-0.225, 0.339) "bottom burner"
    knob 3: upper row (z 2.340), right column             -> burner 3 back right  (0.219, 0.780)
    knob 4: upper row, left column                        -> burner 4 back left   (-0.222, 0.780) "top burner"
  The knobs sit on the front face of the hood box (y 0.675) and face -y.
-->
<mujoco model="kitchen_oven">
  <worldbody>
    <!-- §1.4: ovenroot at world (0.015, 0.458, 0.983), unrotated, static. It is NOT written as a
         body: every body below is a child of the world at world = ovenroot + the §1.4 local
         position quoted in its comment (a static frame body with no geoms still costs kinematics,
         com and rne work every step: flattening it and the counters frame measured -5.8k of 357k
         instructions per mj_step, trajectories identical to 1e-14). -->
      <!-- §1.4: main collision box half (0.5, 0.625, 0.81) at local (-0.017, 0.28, -0.175), mass 5:
           world x -0.502..0.498, y 0.113..1.363, z -0.002..1.618 (top at 1.618: the kettle rests
           on it). Written as two solid columns, the left and the right half (x -0.502..-0.002 and
           -0.002..0.498), each the whole depth (y 0.113..1.363) and z 1.2..1.618, one static body
           each, class kitchen_support (robot + kettle body box). Exposed are the top (z 1.618) and
           the front face (y 0.113) down to z 1.2 (the arm reaches down to z ~1.3); the volume below
           z 1.2 is left out; the 5 kg (static, irrelevant to the dynamics) is split over the columns.
           Why columns (speed, MuJoCo 2.2.2, measured): each geom's broad-phase box and narrow-phase
           bounding sphere is a sphere of radius = its half diagonal around its centre. The former
           2 x 2 top slab tiles (half 0.25 x 0.3125 x 0.04) and 2 front-face tiles were thin, so
           their spheres bulged ~0.36 m above the work surface, where the hand and fingers hover:
           3.6 capsule-box (~3.4k instructions each) + 0.6 box-box arm narrow-phase calls per
           mj_step in the benchmark loop, almost never a contact. Boxes that reach down into the hidden volume put the
           centre low and absorb the front faces, so 6 bodies become 2 (each collidable static body
           costs ~2-4k instructions per mj_step in the broad phase and kinematics).
           DEVIATION (exposed faces unchanged): (1) contacts with the oven are computed in other box
           frames, so they agree only to round-off (from the first step, on the resting kettle:
           1e-14 after 7000 mj_steps); (2) at the front top edge a finger used to touch both the top
           tile and the front tile (two contact pairs across the seam, a stiffer edge); it now
           touches one box: this is where random-action rollouts part (together with the
           counters.xml change: max |qpos| difference 4e-4 and 3e-3 over 1000 Env steps for seeds
           0 and 1, 2e-15 for seed 2; 3e-2 over the bench's 3000-step bare loop); (3) the kettle body box also collides with the front face
           (it was robot-only: a falling kettle now meets the oven front instead of passing into
           it); (4) the kettle on burner 4 (the goal) stands on one column instead of straddling the
           old front / back seam.
           Measured with the counter change (counters.xml), callgrind over `simpl profile --env
           kitchen --steps 100` (4000 mj_steps): 389.3k -> 332.6k instructions per mj_step. -->
      <body name="oven_top_l" childclass="kitchen" pos="-0.252 0.738 1.409"><geom name="oven_top_l" class="kitchen_support" type="box" size="0.25 0.625 0.209" mass="2.5"/></body>
      <body name="oven_top_r" childclass="kitchen" pos="0.248 0.738 1.409"><geom name="oven_top_r" class="kitchen_support" type="box" size="0.25 0.625 0.209" mass="2.5"/></body>
      <!-- §1.4 lists 6 oven handle cylinders but not where; they are left out (front of the oven,
           below the working area). -->

      <!-- §1.4: knob bodies at local (-0.148 / -0.271, 0.22, 1.243 / 1.357), euler (1.57, 0, 0)
           (quat below), so the knob z axis points to world -y; hinge about local z, range
           [-1.57, 0]; collision box half (0.014, 0.048, 0.018) at local z 0.038 (0.01 kg) and cylinder
           r 0.05 half-length 0.008 at z 0.013 (0.01 kg); site at local (0, 0, 0.038).
           Both, as the reference: the tab a finger pushes and the base disk the fingers also
           press on while they twist (without the disk a knob turned 0.63 of the mesh kitchen's
           angle for the same servo targets; docs/kitchen-fidelity.md). -->
      <body name="knob1" childclass="kitchen" pos="-0.133 0.678 2.226" quat="0.70738827 0.70682518 0 0">
        <joint name="knob_Joint_1" class="oven_joint" type="hinge" axis="0 0 1" range="-1.57 0"/>
        <geom name="knob1_handle" class="kitchen_col" type="box" size="0.014 0.048 0.018" pos="0 0 0.038" mass="0.01" rgba="0.2 0.2 0.2 1"/>
        <geom name="knob1_base" class="kitchen_col" type="cylinder" size="0.05 0.008" pos="0 0 0.013" mass="0.01" rgba="0.2 0.2 0.2 1"/>
        <site name="knob1_site" pos="0 0 0.038" size="0.01" group="2"/>
      </body>
      <!-- §1.4: burner bodies at the slide anchors (world (0.221, 0.339, 1.593) etc.), slide along
           world (0,0,-1), range [-0.009, 0] m; explicit inertial 0.01 kg, diag 0.001; stiffness 0 on
           burner 1, 1 on burners 2-4 (as in the joint table). No geoms (the reference has a
           visual plate only; left out to keep the geom count low).
           DEVIATION: the burner slides are written limited="false" (the range is kept as data). The
           knob limit [-1.57, 0] and the 174:1 equality already hold a burner inside [-0.009, 0]
           (1.57 / 174 = 0.009), and at rest both the knob and its burner sit at the 0 end, so the
           reference's redundant burner limits added 3-4 always-active constraint rows (measured
           37.5 -> 33.2 rows per step with the light below, -7.9k of ~365k instructions per mj_step). -->
      <body name="burner1" childclass="kitchen" pos="0.221 0.339 1.593">
        <inertial pos="0 0 0" mass="0.01" diaginertia="0.001 0.001 0.001"/>
        <joint name="burner_Joint_1" class="oven_joint" type="slide" axis="0 0 -1" range="-0.009 0" limited="false" stiffness="0"/>
      </body>

      <body name="knob2" childclass="kitchen" pos="-0.256 0.678 2.226" quat="0.70738827 0.70682518 0 0">
        <joint name="knob_Joint_2" class="oven_joint" type="hinge" axis="0 0 1" range="-1.57 0"/>
        <geom name="knob2_handle" class="kitchen_col" type="box" size="0.014 0.048 0.018" pos="0 0 0.038" mass="0.01" rgba="0.2 0.2 0.2 1"/>
        <geom name="knob2_base" class="kitchen_col" type="cylinder" size="0.05 0.008" pos="0 0 0.013" mass="0.01" rgba="0.2 0.2 0.2 1"/>
        <!-- §1.4: knob2_site world (-0.256, 0.640, 2.226); approach site of "bottom burner". -->
        <site name="knob2_site" pos="0 0 0.038" size="0.01" group="2"/>
      </body>
      <body name="burner2" childclass="kitchen" pos="-0.225 0.339 1.593">
        <inertial pos="0 0 0" mass="0.01" diaginertia="0.001 0.001 0.001"/>
        <joint name="burner_Joint_2" class="oven_joint" type="slide" axis="0 0 -1" range="-0.009 0" limited="false" stiffness="1"/>
      </body>

      <body name="knob3" childclass="kitchen" pos="-0.133 0.678 2.34" quat="0.70738827 0.70682518 0 0">
        <joint name="knob_Joint_3" class="oven_joint" type="hinge" axis="0 0 1" range="-1.57 0"/>
        <geom name="knob3_handle" class="kitchen_col" type="box" size="0.014 0.048 0.018" pos="0 0 0.038" mass="0.01" rgba="0.2 0.2 0.2 1"/>
        <geom name="knob3_base" class="kitchen_col" type="cylinder" size="0.05 0.008" pos="0 0 0.013" mass="0.01" rgba="0.2 0.2 0.2 1"/>
        <site name="knob3_site" pos="0 0 0.038" size="0.01" group="2"/>
      </body>
      <body name="burner3" childclass="kitchen" pos="0.219 0.78 1.593">
        <inertial pos="0 0 0" mass="0.01" diaginertia="0.001 0.001 0.001"/>
        <joint name="burner_Joint_3" class="oven_joint" type="slide" axis="0 0 -1" range="-0.009 0" limited="false" stiffness="1"/>
      </body>

      <body name="knob4" childclass="kitchen" pos="-0.256 0.678 2.34" quat="0.70738827 0.70682518 0 0">
        <joint name="knob_Joint_4" class="oven_joint" type="hinge" axis="0 0 1" range="-1.57 0"/>
        <geom name="knob4_handle" class="kitchen_col" type="box" size="0.014 0.048 0.018" pos="0 0 0.038" mass="0.01" rgba="0.2 0.2 0.2 1"/>
        <geom name="knob4_base" class="kitchen_col" type="cylinder" size="0.05 0.008" pos="0 0 0.013" mass="0.01" rgba="0.2 0.2 0.2 1"/>
        <!-- §1.4: knob4_site world (-0.256, 0.640, 2.340); approach site of "top burner". -->
        <site name="knob4_site" pos="0 0 0.038" size="0.01" group="2"/>
      </body>
      <body name="burner4" childclass="kitchen" pos="-0.222 0.78 1.593">
        <inertial pos="0 0 0" mass="0.01" diaginertia="0.001 0.001 0.001"/>
        <joint name="burner_Joint_4" class="oven_joint" type="slide" axis="0 0 -1" range="-0.009 0" limited="false" stiffness="1"/>
      </body>

    <!-- §1.4: hoodroot at world (0.0, 0.938, 2.33); collision box half (0.502, 0.336, 0.12) at local
         (0, 0.073, -0.046), mass 2: world x -0.502..0.502, y 0.675..1.347, z 2.164..2.404. Static.
         The knobs and the light switch sit on its front face (y 0.675). -->
    <body name="hoodroot" childclass="kitchen" pos="0 0.938 2.33">
      <geom name="hood" class="kitchen_col" type="box" size="0.502 0.336 0.12" pos="0 0.073 -0.046" mass="2"/>
    </body>
  </worldbody>

  <!-- §1.4: each knob drives its burner, knob = 174 x burner (full knob travel -1.57 rad <-> burner
       -0.009 m); default solref (0.02 1), solimp (0.9 0.95 0.001). -->
  <equality>
    <joint name="knob1_burner1" joint1="knob_Joint_1" joint2="burner_Joint_1" polycoef="0 174 0 0 0"/>
    <joint name="knob2_burner2" joint1="knob_Joint_2" joint2="burner_Joint_2" polycoef="0 174 0 0 0"/>
    <joint name="knob3_burner3" joint1="knob_Joint_3" joint2="burner_Joint_3" polycoef="0 174 0 0 0"/>
    <joint name="knob4_burner4" joint1="knob_Joint_4" joint2="burner_Joint_4" polycoef="0 174 0 0 0"/>
  </equality>
</mujoco>
