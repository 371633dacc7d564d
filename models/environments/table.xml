<!-- A table alone on the floor, its top 0.8 m x 0.6 m at z = 0.75 m (the haptic arm's
     working height), centred at (1, 0). The geoms of the body "haptic" are rendered by
     the controller. -->
<mujoco model="table">
  <default>
    <geom contype="0" conaffinity="0"/>
    <default class="wood">
      <geom rgba="0.55 0.38 0.22 1"/>
    </default>
  </default>

  <worldbody>
    <light pos="1 0 3" dir="0 0 -1" directional="true"/>
    <body name="haptic">
      <geom name="floor" type="plane" size="2 2 0.05" rgba="0.72 0.73 0.75 1"/>
      <geom name="table_top" class="wood" type="box" size="0.4 0.3 0.02" pos="1.0 0 0.73"/>
      <geom name="table_leg_1" class="wood" type="cylinder" size="0.025 0.355" pos="0.65 -0.25 0.355"/>
      <geom name="table_leg_2" class="wood" type="cylinder" size="0.025 0.355" pos="1.35 -0.25 0.355"/>
      <geom name="table_leg_3" class="wood" type="cylinder" size="0.025 0.355" pos="0.65 0.25 0.355"/>
      <geom name="table_leg_4" class="wood" type="cylinder" size="0.025 0.355" pos="1.35 0.25 0.355"/>
    </body>
  </worldbody>
</mujoco>
