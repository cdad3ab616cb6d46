<!--
  Franka Panda arm of the simpl Franka Kitchen, written for simpl from the public facts of the
  D4RL kitchen arm and the Panda's reference (README.md §1.3, §1.8). Included by scene.xml;
  not a standalone model (it relies on the compiler/option settings of scene.xml).

  Units: metres, radians, kilograms, seconds, newtons (N·m for hinges).
  Frames: the kitchen (vikashplus/franka derived) link frames of §1.3, NOT the standard DH frames:
  link6 and link7 carry extra twists, see the comments on those bodies. Every body orientation is a
  quaternion (w x y z) computed from the §1.3 values (euler values converted with MuJoCo's default
  eulerseq "xyz", intrinsic, and checked against MuJoCo 2.2.2's own conversion).

  Collision: primitives only (capsules, cylinders and boxes per link; the fingers are the
  reference's own 12 capsules and a box each). The reference uses convex link meshes (§1.3), which
  cost ~10x in MuJoCo 2.2.2 (Part 5); primitives are the intended approximation (Part 4 item 6).
  DEVIATION: each link's shapes are fitted to the reference's hull and stand 1.1-2.1 cm off it
  (per link, measured by `simpl fidelity --env kitchen`: README.md §Collision shapes).
  Robot geoms meet the kitchen, the kettle and each other (contype 9 / conaffinity 8, see
  panda_col); excludes.xml keeps only the link pairs that can touch within the joint limits.

  Inertia: explicit <inertial> per body as the reference's model compiles it (mass, COM,
  principal axes and moments; its link inertias come from the link meshes).
-->
<mujoco model="panda_kitchen_arm">
  <default>
    <!-- §1.3: class panda limited=true; arm armature 0, frictionloss 0. -->
    <default class="panda">
      <joint type="hinge" axis="0 0 1" limited="true" armature="0" frictionloss="0"/>
      <!-- §1.3: panda_arm joints 1-4 damping 100 N·m·s/rad -->
      <default class="panda_arm">
        <joint damping="100"/>
      </default>
      <!-- §1.3: panda_forearm joints 5-7 damping 10 N·m·s/rad -->
      <default class="panda_forearm">
        <joint damping="10"/>
      </default>
      <!-- §1.3: finger slides damping 100 N·s/m, armature 5 kg, range [0, 0.04] m -->
      <default class="panda_finger_joint">
        <joint type="slide" damping="100" armature="5" range="0 0.04"/>
      </default>
      <!-- Visual geoms: never collide, no mass (group 2 is outside inertiagrouprange 3..5). -->
      <default class="panda_visual">
        <geom contype="0" conaffinity="0" group="2" mass="0" rgba="0.95 0.95 0.95 1"/>
      </default>
      <!-- Arm collision shapes: §1.3 panda_col is group 3, contype 1 / conaffinity 1. Here contype
           9 / conaffinity 8: bit 1 meets the kitchen and the kettle, bit 8 the arm itself, so the
           kitchen's bits 2 and 4 never meet the arm; excludes.xml drops the link pairs that
           cannot touch. -->
      <default class="panda_col">
        <geom type="capsule" contype="9" conaffinity="8" group="3" condim="3" mass="0"
              rgba="0.9 0.9 0.9 1"/>
      </default>
      <!-- §1.3 panda_finger geom class: friction (1 0.5 0.0001), solref (0.01 1),
           solimp (0.8 0.9 0.001), margin 0.001 m, condim 6, contype 1, conaffinity 0, group 3. -->
      <default class="panda_finger">
        <geom contype="9" conaffinity="0" group="3" condim="6" margin="0.001" mass="0"
              friction="1 0.5 0.0001" solref="0.01 1" solimp="0.8 0.9 0.001" rgba="0.3 0.3 0.3 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- §1.3 pedestal: cylinder radius 0.12, half-height 0.90 at base-local (-0.04, 0, -0.90); class
         panda_viz in the reference: no collision, no mass. Written as a world-body geom at
         base (0,0,1.8) + yaw(1.57)·(-0.04,0,-0.9) = (-0.00003,-0.04,0.9): MuJoCo 2.2.2 builds a body's
         broad-phase box from ALL its geoms, visual ones included, and the 1.8 m pedestal on link0
         would pair link0 with half the kitchen. -->
    <geom name="panda0_pedestal" class="panda_visual" type="cylinder" size="0.12 0.9" pos="-0.00003 -0.04 0.9"
          quat="0.70738827 0 0 0.70682518" rgba="0.4 0.4 0.4 1"/>
    <!-- §1.3: arm base at world (0, 0, 1.8), euler (0 0 1.57) = yaw +1.57 rad (the reference value,
         kept rather than pi/2), facing +y toward the kitchen. quat = (cos 0.785, 0, 0, sin 0.785).
         The reference puts panda0_link0 at the origin of a separate base body; here link0 is that
         body (same frame, one body fewer). -->
    <body name="panda0_link0" childclass="panda" pos="0 0 1.8" quat="0.70738827 0 0 0.70682518">
      <!-- §1.3 compiled table: link0 2.91242 kg, COM (-0.02919,-0.00088,0.0566). Static (no joint),
           so it does not enter the dynamics. -->
      <inertial pos="-0.0291898 -0.000879465 0.0566032" quat="0.00411744 0.564916 0.0132875 0.825031" mass="2.91242" diaginertia="0.0122527 0.011364 0.00827785"/>
      <!-- Base: a cylinder and a box for the reference's link-0 hull (fitted; the gaps are in
           README.md §Collision shapes). Static, so it meets only the arm (self-collision). -->
      <geom name="panda0_link0_col0" class="panda_col" type="cylinder" pos="-0.0108 0 0.05655" size="0.0794 0.06395"/>
      <geom name="panda0_link0_col1" class="panda_col" type="box" pos="-0.09985 0 0.0273" size="0.03375 0.0604 0.0283"/>

      <!-- §1.3: link1 at (0,0,0.333), identity; joint1 range [-2.8973, 2.8973], damping 100. -->
      <body name="panda0_link1" pos="0 0 0.333">
        <inertial pos="1.1399e-05 -0.0312655 -0.0693733" quat="0.98466 0.174481 -0.000101815 0.000347662" mass="2.7063" diaginertia="0.0160285 0.0150276 0.00533183"/>
        <joint name="panda0_joint1" class="panda_arm" range="-2.8973 2.8973"/>
        <!-- one capsule fitted to the reference's link-1 hull (README.md §Collision shapes) -->
        <geom name="panda0_link1_col" class="panda_col" fromto="0.0004 -0.0013 -0.1385  -0.0002 -0.053 -0.0002" size="0.0652"/>

        <!-- §1.3: link2 at 0, quat (0.707107,-0.707107,0,0); joint2 range [-1.7628, 1.7628]. -->
        <body name="panda0_link2" quat="0.707107 -0.707107 0 0">
          <inertial pos="-1.31766e-05 -0.0703216 0.0311782" quat="0.57484 0.818266 -6.05764e-05 -6.61626e-05" mass="2.73046" diaginertia="0.0163724 0.0153528 0.0053937"/>
          <joint name="panda0_joint2" class="panda_arm" range="-1.7628 1.7628"/>
          <!-- one capsule fitted to the reference's link-2 hull -->
          <geom name="panda0_link2_col" class="panda_col" fromto="0 0.0022 0.0539  0 -0.1415 0.0004" size="0.0641"/>

          <!-- §1.3: link3 at (0,-0.316,0), quat (0.707107,0.707107,0,0); joint3 [-2.8973, 2.8973]. -->
          <body name="panda0_link3" pos="0 -0.316 0" quat="0.707107 0.707107 0 0">
            <inertial pos="0.0443483 0.0249283 -0.03813" quat="0.0615263 0.349824 0.234291 0.904956" mass="2.04104" diaginertia="0.0087048 0.00852619 0.00365919"/>
            <joint name="panda0_joint3" class="panda_arm" range="-2.8973 2.8973"/>
            <!-- one capsule fitted to the reference's link-3 hull -->
            <geom name="panda0_link3_col" class="panda_col" fromto="0.0001 0.0004 -0.0711  0.0817 0.0462 0.002" size="0.0622"/>

            <!-- §1.3: link4 at (0.0825,0,0), quat (0.707107,0.707107,0,0); joint4 [-3.0718, -0.4]
                 (upper limit reduced from the real -0.0698). -->
            <body name="panda0_link4" pos="0.0825 0 0" quat="0.707107 0.707107 0 0">
              <inertial pos="-0.0385503 0.0395256 0.0247162" quat="0.813566 0.465041 0.309792 0.160858" mass="2.08129" diaginertia="0.00900688 0.00883179 0.00377335"/>
              <joint name="panda0_joint4" class="panda_arm" range="-3.0718 -0.4"/>
              <!-- one capsule fitted to the reference's link-4 hull -->
              <geom name="panda0_link4_col" class="panda_col" fromto="0.0038 -0.0047 0.044  -0.0824 0.0791 0.0006" size="0.058"/>

              <!-- §1.3: link5 at (-0.0825,0.384,0), quat (0.707107,-0.707107,0,0); joint5
                   [-2.8973, 2.8973], damping 10. -->
              <body name="panda0_link5" pos="-0.0825 0.384 0" quat="0.707107 -0.707107 0 0">
                <inertial pos="-6.36776e-05 0.0384124 -0.10997" quat="0.990767 -0.135571 0.000963106 0.000694406" mass="3.00049" diaginertia="0.0261858 0.0252422 0.00534818"/>
                <joint name="panda0_joint5" class="panda_forearm" range="-2.8973 2.8973"/>
                <!-- forearm and wrist (joint 6) housing: two capsules fitted to the reference's link-5 hull -->
                <geom name="panda0_link5_col0" class="panda_col" fromto="-0.0076 0.0033 -0.2235  -0.0009 0.0491 -0.0917" size="0.0554"/>
                <geom name="panda0_link5_col1" class="panda_col" fromto="-0.0027 0.0407 -0.0261  0.0061 0.0861 -0.0004" size="0.0592"/>

                <!-- §1.3: link6 at 0, euler (1.57, 0, 1.57) (non-standard frame: the standard Panda
                     frame turned +1.57 about the joint-6 axis), quat computed from that euler.
                     joint6 range [-1.6573, 2.1127]. -->
                <body name="panda0_link6" quat="0.50039816 0.49999984 -0.49960184 0.49999984">
                  <inertial pos="0.0510023 0.00693267 0.00616899" quat="-0.0460841 0.754362 0.044494 0.653325" mass="1.3235" diaginertia="0.00401813 0.00328514 0.00207945"/>
                  <joint name="panda0_joint6" class="panda_forearm" range="-1.6573 2.1127"/>
                  <!-- one capsule fitted to the reference's link-6 hull -->
                  <geom name="panda0_link6_col" class="panda_col" fromto="0.018 -0.0018 0.014  0.0889 0.0105 -0.0009" size="0.0589"/>

                  <!-- §1.3: link7 at (0.088,0,0), euler (1.57, 0, 0.7854) (includes the pi/4 flange
                       twist), quat computed from that euler. joint7 range [-2.8973, 2.8973]. -->
                  <body name="panda0_link7" pos="0.088 0 0" quat="0.65354129 0.65302107 -0.27049089 0.27070637">
                    <!-- §1.3: link7 + hand = 0.2 + 0.81909 = 1.01909 kg, COM (0.00168,0.00168,0.12076). -->
                    <inertial pos="0.00168209 0.00168489 0.120759" quat="0.265413 0.275796 0.665876 0.640392" mass="1.01909" diaginertia="0.00350182 0.00286042 0.00112231"/>
                    <joint name="panda0_joint7" class="panda_forearm" range="-2.8973 2.8973"/>
                    <!-- Flange, the wedge under the hand's +y end, and the hand: three shapes fitted to
                         the reference's link-7 and hand hulls (README.md §Collision shapes). The boxes
                         are in the hand frame (yaw -pi/4, origin at z 0.107). -->
                    <geom name="panda0_link7_col0" class="panda_col" type="cylinder" pos="0 0 0.0796" size="0.0447 0.0271"/>
                    <geom name="panda0_link7_col1" class="panda_col" type="box" pos="0.0385 0.0385 0.0847"
                          quat="0.92388 0 0 -0.382683" size="0.0302 0.0249 0.0213"/>
                    <geom name="panda0_hand_col" class="panda_col" type="box" pos="0 0 0.13015"
                          quat="0.92388 0 0 -0.382683" size="0.0197 0.0932 0.03805"/>
                    <!-- §1.3: site end_effector on link7 at (0,0,0.210), euler (0,0,-0.785398). -->
                    <site name="end_effector" pos="0 0 0.21" quat="0.92387956 0 0 -0.38268336" size="0.01"
                          rgba="1 0 0 1" group="2"/>

                    <!-- §1.3: fingers on link7 at (0,0,0.1654) (= hand + 0.0584), quat
                         (0.92388,0,0,-0.382683): finger frames have the hand orientation. -->
                    <body name="panda0_leftfinger" pos="0 0 0.1654" quat="0.92388 0 0 -0.382683">
                      <!-- §1.3 explicit finger inertial: 0.0927059 kg. -->
                      <inertial pos="-1.57863e-05 0.0118731 0.0434103" quat="0.705868 0.0310348 -0.0314925 0.706962"
                                mass="0.0927059" diaginertia="6.57134e-05 6.09611e-05 1.09932e-05"/>
                      <!-- §1.3: slide finger_joint1, axis (0,1,0), range [0, 0.04] m, damping 100, armature 5 -->
                      <joint name="panda0_finger_joint1" class="panda_finger_joint" axis="0 1 0"/>
                      <!-- §1.3 box: half (0.0185, 0.012, 0.0175) at (0, +0.014, 0.015), euler (+0.03,0,0) -->
                      <geom name="panda0_leftfinger_box" class="panda_finger" type="box" size="0.0185 0.012 0.0175"
                            pos="0 0.014 0.015" quat="0.9998875 0.014999438 0 0"/>
                      <!-- §1.3: 6 crossed capsule pairs, x ±0.009, z 0.035..0.0875, radius 0.011..0.007 -->
                      <geom name="panda0_leftfinger_pad0" class="panda_finger" type="capsule" fromto="0.009 0.006 0.0875  -0.009 0.009 0.0875" size="0.007"/>
                      <geom name="panda0_leftfinger_pad1" class="panda_finger" type="capsule" fromto="0.009 0.009 0.0875  -0.009 0.006 0.0875" size="0.007"/>
                      <geom name="panda0_leftfinger_pad2" class="panda_finger" type="capsule" fromto="0.009 0.007 0.0775  -0.009 0.01 0.0775" size="0.0075"/>
                      <geom name="panda0_leftfinger_pad3" class="panda_finger" type="capsule" fromto="0.009 0.01 0.0775  -0.009 0.007 0.0775" size="0.0075"/>
                      <geom name="panda0_leftfinger_pad4" class="panda_finger" type="capsule" fromto="0.009 0.008 0.0675  -0.009 0.011 0.0675" size="0.0082"/>
                      <geom name="panda0_leftfinger_pad5" class="panda_finger" type="capsule" fromto="0.009 0.011 0.0675  -0.009 0.008 0.0675" size="0.0082"/>
                      <geom name="panda0_leftfinger_pad6" class="panda_finger" type="capsule" fromto="0.009 0.009 0.0575  -0.009 0.012 0.0575" size="0.009"/>
                      <geom name="panda0_leftfinger_pad7" class="panda_finger" type="capsule" fromto="0.009 0.012 0.0575  -0.009 0.009 0.0575" size="0.009"/>
                      <geom name="panda0_leftfinger_pad8" class="panda_finger" type="capsule" fromto="0.009 0.0105 0.0475  -0.009 0.0135 0.0475" size="0.01"/>
                      <geom name="panda0_leftfinger_pad9" class="panda_finger" type="capsule" fromto="0.009 0.0135 0.0475  -0.009 0.0105 0.0475" size="0.01"/>
                      <geom name="panda0_leftfinger_pad10" class="panda_finger" type="capsule" fromto="0.009 0.012 0.035  -0.009 0.015 0.035" size="0.011"/>
                      <geom name="panda0_leftfinger_pad11" class="panda_finger" type="capsule" fromto="0.009 0.015 0.035  -0.009 0.012 0.035" size="0.011"/>
                    </body>
                    <body name="panda0_rightfinger" pos="0 0 0.1654" quat="0.92388 0 0 -0.382683">
                      <inertial pos="1.57863e-05 -0.0118731 0.0434103" quat="0.705868 -0.0310348 0.0314925 0.706962"
                                mass="0.0927059" diaginertia="6.57134e-05 6.09611e-05 1.09932e-05"/>
                      <!-- §1.3: slide finger_joint2, axis (0,-1,0) -->
                      <joint name="panda0_finger_joint2" class="panda_finger_joint" axis="0 -1 0"/>
                      <!-- mirror (y -> -y) of the left finger -->
                      <geom name="panda0_rightfinger_box" class="panda_finger" type="box" size="0.0185 0.012 0.0175"
                            pos="0 -0.014 0.015" quat="0.9998875 -0.014999438 0 0"/>
                      <geom name="panda0_rightfinger_pad0" class="panda_finger" type="capsule" fromto="0.009 -0.006 0.0875  -0.009 -0.009 0.0875" size="0.007"/>
                      <geom name="panda0_rightfinger_pad1" class="panda_finger" type="capsule" fromto="0.009 -0.009 0.0875  -0.009 -0.006 0.0875" size="0.007"/>
                      <geom name="panda0_rightfinger_pad2" class="panda_finger" type="capsule" fromto="0.009 -0.007 0.0775  -0.009 -0.01 0.0775" size="0.0075"/>
                      <geom name="panda0_rightfinger_pad3" class="panda_finger" type="capsule" fromto="0.009 -0.01 0.0775  -0.009 -0.007 0.0775" size="0.0075"/>
                      <geom name="panda0_rightfinger_pad4" class="panda_finger" type="capsule" fromto="0.009 -0.008 0.0675  -0.009 -0.011 0.0675" size="0.0082"/>
                      <geom name="panda0_rightfinger_pad5" class="panda_finger" type="capsule" fromto="0.009 -0.011 0.0675  -0.009 -0.008 0.0675" size="0.0082"/>
                      <geom name="panda0_rightfinger_pad6" class="panda_finger" type="capsule" fromto="0.009 -0.009 0.0575  -0.009 -0.012 0.0575" size="0.009"/>
                      <geom name="panda0_rightfinger_pad7" class="panda_finger" type="capsule" fromto="0.009 -0.012 0.0575  -0.009 -0.009 0.0575" size="0.009"/>
                      <geom name="panda0_rightfinger_pad8" class="panda_finger" type="capsule" fromto="0.009 -0.0105 0.0475  -0.009 -0.0135 0.0475" size="0.01"/>
                      <geom name="panda0_rightfinger_pad9" class="panda_finger" type="capsule" fromto="0.009 -0.0135 0.0475  -0.009 -0.0105 0.0475" size="0.01"/>
                      <geom name="panda0_rightfinger_pad10" class="panda_finger" type="capsule" fromto="0.009 -0.012 0.035  -0.009 -0.015 0.035" size="0.011"/>
                      <geom name="panda0_rightfinger_pad11" class="panda_finger" type="capsule" fromto="0.009 -0.015 0.035  -0.009 -0.012 0.035" size="0.011"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- §1.3 actuators: 9 position servos, gear 1, no kv; force = kp (ctrl - q) clamped to forcerange;
       ctrl and force both limited. kp in N·m/rad (N/m for fingers), forcerange in N·m (N). -->
  <actuator>
    <position name="panda0_joint1" joint="panda0_joint1" gear="1" kp="870" ctrllimited="true" ctrlrange="-2.9671 2.9671" forcelimited="true" forcerange="-87 87"/>
    <position name="panda0_joint2" joint="panda0_joint2" gear="1" kp="870" ctrllimited="true" ctrlrange="-1.8326 1.8326" forcelimited="true" forcerange="-87 87"/>
    <position name="panda0_joint3" joint="panda0_joint3" gear="1" kp="870" ctrllimited="true" ctrlrange="-2.9671 2.9671" forcelimited="true" forcerange="-87 87"/>
    <position name="panda0_joint4" joint="panda0_joint4" gear="1" kp="870" ctrllimited="true" ctrlrange="-3.1416 0.0" forcelimited="true" forcerange="-87 87"/>
    <position name="panda0_joint5" joint="panda0_joint5" gear="1" kp="120" ctrllimited="true" ctrlrange="-2.9671 2.9671" forcelimited="true" forcerange="-12 12"/>
    <position name="panda0_joint6" joint="panda0_joint6" gear="1" kp="120" ctrllimited="true" ctrlrange="-3.7525 2.1817" forcelimited="true" forcerange="-12 12"/>
    <position name="panda0_joint7" joint="panda0_joint7" gear="1" kp="120" ctrllimited="true" ctrlrange="-2.9671 2.9671" forcelimited="true" forcerange="-12 12"/>
    <position name="r_gripper_finger_joint" joint="panda0_finger_joint1" gear="1" kp="500" ctrllimited="true" ctrlrange="0 0.04" forcelimited="true" forcerange="-70 70"/>
    <position name="l_gripper_finger_joint" joint="panda0_finger_joint2" gear="1" kp="500" ctrllimited="true" ctrlrange="0 0.04" forcelimited="true" forcerange="-70 70"/>
  </actuator>
</mujoco>
