<!--
  simpl Franka Kitchen: contact exclusions. Included by scene.xml. Written for simpl.

  Every body pair below is one that can NEVER make a contact under the contype/conaffinity scheme
  documented in the scene.xml header: no geom of one body and geom of the other satisfies
  (ct1 & ca2) || (ct2 & ca1). Excluding them therefore changes no contact and no physics; it only
  saves work. Reason (MuJoCo 2.2.2, measured): the broad phase does not look at the bitmasks, so
  every overlapping body pair it reports (about 52 a step in the benchmark: doors against their
  carcasses, knobs against the hood, arm links against each other, ...) enters the geom-pair loop,
  where each geom pair costs ~130 instructions before the bitmask rejects it. An excluded pair is
  skipped before that loop (a merge against this sorted list). Measured over the benchmark's
  random-action loop (valgrind callgrind, 1600 mj_steps): mj_collision 136k -> 122k instructions
  per mj_step (mj_step 381k -> 368k), and with the split sink 245 -> 100 geom-pair tests per
  mj_step; trajectories bit-identical to the model without this file.

  The list is complete for the model as written: every pair of bodies that both own collidable
  geoms, are not both welded to the world (MuJoCo's broad phase already drops those) and have no
  compatible geom pair. KEEP IT IN SYNC: after changing a geom's contype/conaffinity, adding or
  renaming a collidable body, regenerate it with that rule (a renamed body fails to compile; a
  pair made compatible by a bitmask change but still listed here would silently never collide).
-->
<mujoco model="kitchen_excludes">
  <contact>
    <!-- arm - arm (robot geoms have conaffinity 0; MuJoCo only drops parent-child pairs, and only
         at the geom level, after the broad phase): 36 pairs -->
    <exclude body1="panda0_link1" body2="panda0_link2"/>
    <exclude body1="panda0_link1" body2="panda0_link3"/>
    <exclude body1="panda0_link1" body2="panda0_link4"/>
    <exclude body1="panda0_link1" body2="panda0_link5"/>
    <exclude body1="panda0_link1" body2="panda0_link6"/>
    <exclude body1="panda0_link1" body2="panda0_link7"/>
    <exclude body1="panda0_link1" body2="panda0_leftfinger"/>
    <exclude body1="panda0_link1" body2="panda0_rightfinger"/>
    <exclude body1="panda0_link2" body2="panda0_link3"/>
    <exclude body1="panda0_link2" body2="panda0_link4"/>
    <exclude body1="panda0_link2" body2="panda0_link5"/>
    <exclude body1="panda0_link2" body2="panda0_link6"/>
    <exclude body1="panda0_link2" body2="panda0_link7"/>
    <exclude body1="panda0_link2" body2="panda0_leftfinger"/>
    <exclude body1="panda0_link2" body2="panda0_rightfinger"/>
    <exclude body1="panda0_link3" body2="panda0_link4"/>
    <exclude body1="panda0_link3" body2="panda0_link5"/>
    <exclude body1="panda0_link3" body2="panda0_link6"/>
    <exclude body1="panda0_link3" body2="panda0_link7"/>
    <exclude body1="panda0_link3" body2="panda0_leftfinger"/>
    <exclude body1="panda0_link3" body2="panda0_rightfinger"/>
    <exclude body1="panda0_link4" body2="panda0_link5"/>
    <exclude body1="panda0_link4" body2="panda0_link6"/>
    <exclude body1="panda0_link4" body2="panda0_link7"/>
    <exclude body1="panda0_link4" body2="panda0_leftfinger"/>
    <exclude body1="panda0_link4" body2="panda0_rightfinger"/>
    <exclude body1="panda0_link5" body2="panda0_link6"/>
    <exclude body1="panda0_link5" body2="panda0_link7"/>
    <exclude body1="panda0_link5" body2="panda0_leftfinger"/>
    <exclude body1="panda0_link5" body2="panda0_rightfinger"/>
    <exclude body1="panda0_link6" body2="panda0_link7"/>
    <exclude body1="panda0_link6" body2="panda0_leftfinger"/>
    <exclude body1="panda0_link6" body2="panda0_rightfinger"/>
    <exclude body1="panda0_link7" body2="panda0_leftfinger"/>
    <exclude body1="panda0_link7" body2="panda0_rightfinger"/>
    <exclude body1="panda0_leftfinger" body2="panda0_rightfinger"/>
    <!-- moving kitchen part - moving kitchen part (all kitchen geoms have contype 0): 36 pairs -->
    <exclude body1="knob1" body2="knob2"/>
    <exclude body1="knob1" body2="knob3"/>
    <exclude body1="knob1" body2="knob4"/>
    <exclude body1="knob1" body2="lightswitchroot"/>
    <exclude body1="knob1" body2="slidelink"/>
    <exclude body1="knob1" body2="hingeleftdoor"/>
    <exclude body1="knob1" body2="hingerightdoor"/>
    <exclude body1="knob1" body2="microdoorroot"/>
    <exclude body1="knob2" body2="knob3"/>
    <exclude body1="knob2" body2="knob4"/>
    <exclude body1="knob2" body2="lightswitchroot"/>
    <exclude body1="knob2" body2="slidelink"/>
    <exclude body1="knob2" body2="hingeleftdoor"/>
    <exclude body1="knob2" body2="hingerightdoor"/>
    <exclude body1="knob2" body2="microdoorroot"/>
    <exclude body1="knob3" body2="knob4"/>
    <exclude body1="knob3" body2="lightswitchroot"/>
    <exclude body1="knob3" body2="slidelink"/>
    <exclude body1="knob3" body2="hingeleftdoor"/>
    <exclude body1="knob3" body2="hingerightdoor"/>
    <exclude body1="knob3" body2="microdoorroot"/>
    <exclude body1="knob4" body2="lightswitchroot"/>
    <exclude body1="knob4" body2="slidelink"/>
    <exclude body1="knob4" body2="hingeleftdoor"/>
    <exclude body1="knob4" body2="hingerightdoor"/>
    <exclude body1="knob4" body2="microdoorroot"/>
    <exclude body1="lightswitchroot" body2="slidelink"/>
    <exclude body1="lightswitchroot" body2="hingeleftdoor"/>
    <exclude body1="lightswitchroot" body2="hingerightdoor"/>
    <exclude body1="lightswitchroot" body2="microdoorroot"/>
    <exclude body1="slidelink" body2="hingeleftdoor"/>
    <exclude body1="slidelink" body2="hingerightdoor"/>
    <exclude body1="slidelink" body2="microdoorroot"/>
    <exclude body1="hingeleftdoor" body2="hingerightdoor"/>
    <exclude body1="hingeleftdoor" body2="microdoorroot"/>
    <exclude body1="hingerightdoor" body2="microdoorroot"/>
    <!-- moving kitchen part - static kitchen body (contype 0 on both sides): 144 pairs -->
    <exclude body1="floor_tile" body2="knob1"/>
    <exclude body1="floor_tile" body2="knob2"/>
    <exclude body1="floor_tile" body2="knob3"/>
    <exclude body1="floor_tile" body2="knob4"/>
    <exclude body1="floor_tile" body2="lightswitchroot"/>
    <exclude body1="floor_tile" body2="slidelink"/>
    <exclude body1="floor_tile" body2="hingeleftdoor"/>
    <exclude body1="floor_tile" body2="hingerightdoor"/>
    <exclude body1="floor_tile" body2="microdoorroot"/>
    <exclude body1="oven_top_l" body2="knob1"/>
    <exclude body1="oven_top_l" body2="knob2"/>
    <exclude body1="oven_top_l" body2="knob3"/>
    <exclude body1="oven_top_l" body2="knob4"/>
    <exclude body1="oven_top_l" body2="lightswitchroot"/>
    <exclude body1="oven_top_l" body2="slidelink"/>
    <exclude body1="oven_top_l" body2="hingeleftdoor"/>
    <exclude body1="oven_top_l" body2="hingerightdoor"/>
    <exclude body1="oven_top_l" body2="microdoorroot"/>
    <exclude body1="oven_top_r" body2="knob1"/>
    <exclude body1="oven_top_r" body2="knob2"/>
    <exclude body1="oven_top_r" body2="knob3"/>
    <exclude body1="oven_top_r" body2="knob4"/>
    <exclude body1="oven_top_r" body2="lightswitchroot"/>
    <exclude body1="oven_top_r" body2="slidelink"/>
    <exclude body1="oven_top_r" body2="hingeleftdoor"/>
    <exclude body1="oven_top_r" body2="hingerightdoor"/>
    <exclude body1="oven_top_r" body2="microdoorroot"/>
    <exclude body1="knob1" body2="hoodroot"/>
    <exclude body1="knob1" body2="slide"/>
    <exclude body1="knob1" body2="hingecab"/>
    <exclude body1="knob1" body2="microroot"/>
    <exclude body1="knob1" body2="counter_top0"/>
    <exclude body1="knob1" body2="counter_top1"/>
    <exclude body1="knob1" body2="counter_top2"/>
    <exclude body1="knob1" body2="counter_top3"/>
    <exclude body1="knob1" body2="counter_top4"/>
    <exclude body1="knob1" body2="counter_top5"/>
    <exclude body1="knob1" body2="sink_front"/>
    <exclude body1="knob1" body2="sink_rim_left"/>
    <exclude body1="knob1" body2="sink_basin"/>
    <exclude body1="knob2" body2="hoodroot"/>
    <exclude body1="knob2" body2="slide"/>
    <exclude body1="knob2" body2="hingecab"/>
    <exclude body1="knob2" body2="microroot"/>
    <exclude body1="knob2" body2="counter_top0"/>
    <exclude body1="knob2" body2="counter_top1"/>
    <exclude body1="knob2" body2="counter_top2"/>
    <exclude body1="knob2" body2="counter_top3"/>
    <exclude body1="knob2" body2="counter_top4"/>
    <exclude body1="knob2" body2="counter_top5"/>
    <exclude body1="knob2" body2="sink_front"/>
    <exclude body1="knob2" body2="sink_rim_left"/>
    <exclude body1="knob2" body2="sink_basin"/>
    <exclude body1="knob3" body2="hoodroot"/>
    <exclude body1="knob3" body2="slide"/>
    <exclude body1="knob3" body2="hingecab"/>
    <exclude body1="knob3" body2="microroot"/>
    <exclude body1="knob3" body2="counter_top0"/>
    <exclude body1="knob3" body2="counter_top1"/>
    <exclude body1="knob3" body2="counter_top2"/>
    <exclude body1="knob3" body2="counter_top3"/>
    <exclude body1="knob3" body2="counter_top4"/>
    <exclude body1="knob3" body2="counter_top5"/>
    <exclude body1="knob3" body2="sink_front"/>
    <exclude body1="knob3" body2="sink_rim_left"/>
    <exclude body1="knob3" body2="sink_basin"/>
    <exclude body1="knob4" body2="hoodroot"/>
    <exclude body1="knob4" body2="slide"/>
    <exclude body1="knob4" body2="hingecab"/>
    <exclude body1="knob4" body2="microroot"/>
    <exclude body1="knob4" body2="counter_top0"/>
    <exclude body1="knob4" body2="counter_top1"/>
    <exclude body1="knob4" body2="counter_top2"/>
    <exclude body1="knob4" body2="counter_top3"/>
    <exclude body1="knob4" body2="counter_top4"/>
    <exclude body1="knob4" body2="counter_top5"/>
    <exclude body1="knob4" body2="sink_front"/>
    <exclude body1="knob4" body2="sink_rim_left"/>
    <exclude body1="knob4" body2="sink_basin"/>
    <exclude body1="hoodroot" body2="lightswitchroot"/>
    <exclude body1="hoodroot" body2="slidelink"/>
    <exclude body1="hoodroot" body2="hingeleftdoor"/>
    <exclude body1="hoodroot" body2="hingerightdoor"/>
    <exclude body1="hoodroot" body2="microdoorroot"/>
    <exclude body1="lightswitchroot" body2="slide"/>
    <exclude body1="lightswitchroot" body2="hingecab"/>
    <exclude body1="lightswitchroot" body2="microroot"/>
    <exclude body1="lightswitchroot" body2="counter_top0"/>
    <exclude body1="lightswitchroot" body2="counter_top1"/>
    <exclude body1="lightswitchroot" body2="counter_top2"/>
    <exclude body1="lightswitchroot" body2="counter_top3"/>
    <exclude body1="lightswitchroot" body2="counter_top4"/>
    <exclude body1="lightswitchroot" body2="counter_top5"/>
    <exclude body1="lightswitchroot" body2="sink_front"/>
    <exclude body1="lightswitchroot" body2="sink_rim_left"/>
    <exclude body1="lightswitchroot" body2="sink_basin"/>
    <exclude body1="slide" body2="slidelink"/>
    <exclude body1="slide" body2="hingeleftdoor"/>
    <exclude body1="slide" body2="hingerightdoor"/>
    <exclude body1="slide" body2="microdoorroot"/>
    <exclude body1="slidelink" body2="hingecab"/>
    <exclude body1="slidelink" body2="microroot"/>
    <exclude body1="slidelink" body2="counter_top0"/>
    <exclude body1="slidelink" body2="counter_top1"/>
    <exclude body1="slidelink" body2="counter_top2"/>
    <exclude body1="slidelink" body2="counter_top3"/>
    <exclude body1="slidelink" body2="counter_top4"/>
    <exclude body1="slidelink" body2="counter_top5"/>
    <exclude body1="slidelink" body2="sink_front"/>
    <exclude body1="slidelink" body2="sink_rim_left"/>
    <exclude body1="slidelink" body2="sink_basin"/>
    <exclude body1="hingecab" body2="hingeleftdoor"/>
    <exclude body1="hingecab" body2="hingerightdoor"/>
    <exclude body1="hingecab" body2="microdoorroot"/>
    <exclude body1="hingeleftdoor" body2="microroot"/>
    <exclude body1="hingeleftdoor" body2="counter_top0"/>
    <exclude body1="hingeleftdoor" body2="counter_top1"/>
    <exclude body1="hingeleftdoor" body2="counter_top2"/>
    <exclude body1="hingeleftdoor" body2="counter_top3"/>
    <exclude body1="hingeleftdoor" body2="counter_top4"/>
    <exclude body1="hingeleftdoor" body2="counter_top5"/>
    <exclude body1="hingeleftdoor" body2="sink_front"/>
    <exclude body1="hingeleftdoor" body2="sink_rim_left"/>
    <exclude body1="hingeleftdoor" body2="sink_basin"/>
    <exclude body1="hingerightdoor" body2="microroot"/>
    <exclude body1="hingerightdoor" body2="counter_top0"/>
    <exclude body1="hingerightdoor" body2="counter_top1"/>
    <exclude body1="hingerightdoor" body2="counter_top2"/>
    <exclude body1="hingerightdoor" body2="counter_top3"/>
    <exclude body1="hingerightdoor" body2="counter_top4"/>
    <exclude body1="hingerightdoor" body2="counter_top5"/>
    <exclude body1="hingerightdoor" body2="sink_front"/>
    <exclude body1="hingerightdoor" body2="sink_rim_left"/>
    <exclude body1="hingerightdoor" body2="sink_basin"/>
    <exclude body1="microroot" body2="microdoorroot"/>
    <exclude body1="microdoorroot" body2="counter_top0"/>
    <exclude body1="microdoorroot" body2="counter_top1"/>
    <exclude body1="microdoorroot" body2="counter_top2"/>
    <exclude body1="microdoorroot" body2="counter_top3"/>
    <exclude body1="microdoorroot" body2="counter_top4"/>
    <exclude body1="microdoorroot" body2="counter_top5"/>
    <exclude body1="microdoorroot" body2="sink_front"/>
    <exclude body1="microdoorroot" body2="sink_rim_left"/>
    <exclude body1="microdoorroot" body2="sink_basin"/>
    <!-- arm - floor tile (class kitchen_far: kettle body box only): 9 pairs -->
    <exclude body1="floor_tile" body2="panda0_link1"/>
    <exclude body1="floor_tile" body2="panda0_link2"/>
    <exclude body1="floor_tile" body2="panda0_link3"/>
    <exclude body1="floor_tile" body2="panda0_link4"/>
    <exclude body1="floor_tile" body2="panda0_link5"/>
    <exclude body1="floor_tile" body2="panda0_link6"/>
    <exclude body1="floor_tile" body2="panda0_link7"/>
    <exclude body1="floor_tile" body2="panda0_leftfinger"/>
    <exclude body1="floor_tile" body2="panda0_rightfinger"/>
  </contact>
</mujoco>
