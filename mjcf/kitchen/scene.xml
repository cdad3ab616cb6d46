<!--
  simpl Franka Kitchen: top model file, written for simpl from the public facts of the D4RL
  kitchen (sources, frames, joint order, collision classes and the reasons for the geometry:
  README.md beside this file; measurements: CHANGELOG.md). Units: m, rad, kg, s, N.

  The includes below MUST stay in this order (panda, oven, lightswitch, slidecabinet,
  hingecabinet, microwave, kettle): MuJoCo numbers joints in depth-first body order, and the
  qpos layout is D4RL's (README.md).
-->
<mujoco model="simpl_franka_kitchen">
  <!-- §1.2: angle radian, inertiafromgeom auto, inertiagrouprange 3 5 (collision groups carry the
       mass; visual groups 1/2 do not). Part 5: autolimits (accepted by 2.2.2; every limited element
       below also states limited/ctrllimited/forcelimited explicitly where it matters). -->
  <compiler angle="radian" autolimits="true" inertiafromgeom="auto" inertiagrouprange="3 5"/>

  <!-- §1.2: timestep 0.002 s; all other options MuJoCo defaults (written out): Euler, Newton,
       100 iterations, tolerance 1e-8, pyramidal cone, gravity -9.81 m/s^2, no noslip.
       (MuJoCo 2.2.2 has no ls_iterations option.) -->
  <!-- DEVIATION (numerics only): jacobian="sparse" instead of the default "auto" (= dense for
       nv < 60). Same constraint model and solver, only the storage of the constraint Jacobian and of
       the Newton Hessian factor differs (results agree to round-off); measured 33 -> 28 us per step,
       since the 29-dof system is block diagonal (arm, 14 one-dof objects, kettle). -->
  <option timestep="0.002" integrator="Euler" solver="Newton" iterations="100" tolerance="1e-8"
          cone="pyramidal" jacobian="sparse" gravity="0 0 -9.81" noslip_iterations="0"/>

  <!-- §1.2: D4RL uses njmax 1000 / nconmax 1000. In MuJoCo 2.2.2 these are fixed preallocations
       in mjData (no dynamic arena): njmax rows of the constraint arrays (efc_AR alone is
       njmax x njmax doubles) and nconmax contacts; exceeding either raises mjWARN_CNSTRFULL /
       mjWARN_CONTACTFULL and drops constraints. The default stack (nstack) also grows with njmax.
       Measured: njmax 1000 / nconmax 1000 -> 13.4 MB buffer + 42.8 MB stack per mjData;
       njmax 500 / nconmax 100 -> 3.5 MB + 11.4 MB. Use at rest: 37-40 rows, 4 contacts; peak over
       20000 steps of random arm motion: 78 rows, 14 contacts, 5070 stack doubles. So 500 / 100 keeps
       a >6x margin. -->
  <size njmax="500" nconmax="100"/>

  <!-- Kitchen classes (§1.4). The arm classes live in panda.xml. -->
  <default>
    <default class="kitchen">
      <joint limited="true"/>
      <!-- §1.4: kitchen visual geoms group 1, contype 0, conaffinity 0 (no mass: group 1 is
           outside inertiagrouprange). -->
      <default class="kitchen_visual">
        <geom contype="0" conaffinity="0" group="1" mass="0"/>
      </default>
      <!-- §1.4: kitchen collision geoms group 4, contype 0, conaffinity 1 (here 7 = robot bit 1 +
           kettle bits 2|4, see the header), margin 0.001 m;
           solref (0.02 1), solimp (0.9 0.95 0.001) (= MuJoCo defaults), friction (1 0.005 0.0001). -->
      <default class="kitchen_col">
        <geom contype="0" conaffinity="7" group="4" margin="0.001" condim="3"
              friction="1 0.005 0.0001" solref="0.02 1" solimp="0.9 0.95 0.001" rgba="0.7 0.7 0.7 1"/>
        <!-- §1.4: microwave and hinge-cabinet collision classes use solimp (0.8 0.9 0.01). -->
        <default class="kitchen_col_soft">
          <geom solimp="0.8 0.9 0.01"/>
        </default>
        <!-- Support surfaces (oven top, counter top): robot + kettle body box only. -->
        <default class="kitchen_support">
          <geom conaffinity="3"/>
        </default>
        <!-- Beyond the arm's reach (floor): kettle body box only. -->
        <default class="kitchen_far">
          <geom conaffinity="2"/>
        </default>
      </default>
      <!-- §1.4: kettle collision condim 4, margin 0.001 m, solimp (0.8 0.9 0.01), solref
           (0.02 1), friction (1 0.005 0.0001). contype 4 / conaffinity 1 here (the body box
           overrides contype to 6), see the header. -->
      <default class="kettle_col">
        <geom contype="4" conaffinity="1" group="4" condim="4" margin="0.001" friction="1 0.005 0.0001"
              solimp="0.8 0.9 0.01" solref="0.02 1" rgba="0.85 0.45 0.2 1"/>
      </default>
      <!-- §1.4: oven class joints (knobs, burners, light): damping 2, armature 0.001,
           frictionloss 0 (the light switch and light slide set frictionloss 1 explicitly). -->
      <default class="oven_joint">
        <joint damping="2" armature="0.001" frictionloss="0"/>
      </default>
      <!-- §1.4: microwave, slidecabinet, hingecabinet, counters classes: damping 2,
           frictionloss 2, armature 0.01. -->
      <default class="cabinet_joint">
        <joint damping="2" frictionloss="2" armature="0.01"/>
      </default>
    </default>
  </default>

  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>

  <worldbody>
    <light name="sun" directional="true" pos="0 0 4" dir="0.2 0.4 -1" diffuse="0.7 0.7 0.7"/>
    <!-- §1.4: floor plane at z = 0, condim 3. Here the plane is VISUAL ONLY and a dropped kettle is
         caught by the floor tile below (same surface z = 0). Reason: in MuJoCo 2.2.2 a collidable
         plane pairs with every body in the broad phase (measured +1 us per step). The arm cannot reach
         below z ~1.3, so only the kettle body box needs the floor (class kitchen_far). -->
    <geom name="floor" type="plane" size="4 4 0.1" pos="0 0 0" contype="0" conaffinity="0" group="0"
          rgba="0.45 0.45 0.5 1"/>
    <!-- One box, half (1.2, 0.6, 0.05), top at z 0, covering x -1.2..1.2, y -1.05..0.15: where a kettle
         knocked off the oven top or dropped by the arm lands (in front of the oven and counters;
         off the sides it lands on the counter top or in the sink). Its bounding box stays below
         z 1.3, away from the arm. -->
    <body name="floor_tile" childclass="kitchen" pos="0 -0.45 -0.05">
      <geom name="floor_tile" class="kitchen_far" type="box" size="1.2 0.6 0.05" condim="3" rgba="0.45 0.45 0.5 1"/>
    </body>
  </worldbody>

  <!-- Order matters (qpos layout, see header). -->
  <include file="panda.xml"/>
  <include file="objects/oven.xml"/>
  <include file="objects/lightswitch.xml"/>
  <include file="objects/slidecabinet.xml"/>
  <include file="objects/hingecabinet.xml"/>
  <include file="objects/microwave.xml"/>
  <include file="objects/kettle.xml"/>
  <include file="objects/counters.xml"/>
  <include file="objects/walls.xml"/>
  <!-- Body pairs that cannot collide under the bitmasks above, skipped before the geom loop. -->
  <include file="excludes.xml"/>

  <!-- §1.6 "Initial state": the D4RL/gymnasium init_qpos (30 values, qvel 0). The kettle quaternion
       is unnormalised (w = 1.00618764) exactly as given; MuJoCo normalises quaternions on use.
       ctrl = the 9 robot values (MuJoCo clamps ctrl[7] = 0.0479 to the finger ctrlrange 0.04). -->
  <keyframe>
    <key name="init"
         qpos="0.148388023 -1.76848573 1.84390296 -2.4768576 0.260252026 0.712533105 1.59515394 0.0479267505 0.0371350919
               -2.66279850e-04 -5.18043486e-05 3.12877220e-05 -4.51199853e-05 -3.90842156e-06 -4.22629655e-05
               6.28065475e-05 4.04984708e-05 4.62730939e-04 -2.26906415e-04 -4.65501369e-04 -6.44129196e-03
               -1.77048263e-03 1.08009684e-03
               -0.26939744 0.350383255 1.61944683 1.00618764 0.0040639512 -0.00662095997 -0.000268278933"
         ctrl="0.148388023 -1.76848573 1.84390296 -2.4768576 0.260252026 0.712533105 1.59515394 0.0479267505 0.0371350919"/>
  </keyframe>
</mujoco>
