<!-- A 4 m x 3 m room to walk through and touch: four walls (a corner at each end of the
     south wall), a doorway in the east wall, a round pillar and a table at the haptic
     arm's working height. The interior spans x in [0, 4] m, y in [0, 3] m.

     The geoms of the body "haptic" are the surfaces the controller renders (boxes,
     planes, cylinders, capsules, spheres); they never take part in the physics. Every
     other geom is scenery. -->
<mujoco model="room">
  <default>
    <geom contype="0" conaffinity="0"/>
    <default class="wall">
      <geom type="box" rgba="0.80 0.78 0.72 0.35"/>
    </default>
    <default class="wood">
      <geom rgba="0.55 0.38 0.22 1"/>
    </default>
  </default>

  <worldbody>
    <light pos="2 1.5 3" dir="0 0 -1" directional="true"/>
    <body name="haptic">
      <geom name="floor" type="plane" size="2.5 2 0.05" pos="2 1.5 0" rgba="0.72 0.73 0.75 1"/>
      <!-- walls: 0.1 m thick, 2.4 m tall; inner faces at y = 0, y = 3, x = 0, x = 4 -->
      <geom name="south_wall" class="wall" size="2.1 0.05 1.2" pos="2 -0.05 1.2"/>
      <geom name="north_wall" class="wall" size="2.1 0.05 1.2" pos="2 3.05 1.2"/>
      <!-- (walls overlap at the corners, so that each inner face runs into the corner) -->
      <geom name="west_wall" class="wall" size="0.05 1.6 1.2" pos="-0.05 1.5 1.2"/>
      <!-- the east wall has a doorway 0.9 m wide (y in [1.5, 2.4]), 2.0 m high -->
      <geom name="east_wall_south" class="wall" size="0.05 0.8 1.2" pos="4.05 0.7 1.2"/>
      <geom name="east_wall_north" class="wall" size="0.05 0.35 1.2" pos="4.05 2.75 1.2"/>
      <geom name="east_lintel" class="wall" size="0.05 0.45 0.2" pos="4.05 1.95 2.2"/>
      <geom name="pillar" type="cylinder" size="0.12 1.2" pos="2.8 2.0 1.2"
            rgba="0.62 0.66 0.72 0.8"/>
      <!-- the table: its top at z = 0.75 m, 0.8 m x 0.6 m -->
      <geom name="table_top" class="wood" type="box" size="0.4 0.3 0.02" pos="1.0 2.3 0.73"/>
      <geom name="table_leg_1" class="wood" type="cylinder" size="0.025 0.355" pos="0.65 2.05 0.355"/>
      <geom name="table_leg_2" class="wood" type="cylinder" size="0.025 0.355" pos="1.35 2.05 0.355"/>
      <geom name="table_leg_3" class="wood" type="cylinder" size="0.025 0.355" pos="0.65 2.55 0.355"/>
      <geom name="table_leg_4" class="wood" type="cylinder" size="0.025 0.355" pos="1.35 2.55 0.355"/>
    </body>
  </worldbody>
</mujoco>
