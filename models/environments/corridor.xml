<!-- A corridor 6 m long and 1.6 m wide (x in [0, 6] m, y in [0, 1.6] m): on the south
     side a row of thin glass panels (1 cm: the walls a penalty renderer pops through),
     on the north side a wall with a handrail (a capsule) at hand height, and an end
     wall at x = 6 m.

     The geoms of the body "haptic" are rendered by the controller; the rest is scenery. -->
<mujoco model="corridor">
  <default>
    <geom contype="0" conaffinity="0"/>
  </default>

  <worldbody>
    <light pos="3 0.8 3" dir="0 0 -1" directional="true"/>
    <body name="haptic">
      <geom name="floor" type="plane" size="3.5 1.5 0.05" pos="3 0.8 0" rgba="0.72 0.73 0.75 1"/>
      <geom name="glass_1" type="box" size="1.0 0.005 1.2" pos="1.0 -0.005 1.2" rgba="0.6 0.8 0.95 0.3"/>
      <geom name="glass_2" type="box" size="1.0 0.005 1.2" pos="3.0 -0.005 1.2" rgba="0.6 0.8 0.95 0.3"/>
      <geom name="glass_3" type="box" size="1.0 0.005 1.2" pos="5.0 -0.005 1.2" rgba="0.6 0.8 0.95 0.3"/>
      <geom name="north_wall" type="box" size="3.05 0.05 1.2" pos="3 1.65 1.2" rgba="0.80 0.78 0.72 0.35"/>
      <geom name="end_wall" type="box" size="0.05 0.9 1.2" pos="6.05 0.8 1.2" rgba="0.80 0.78 0.72 0.35"/>
      <geom name="handrail" type="capsule" size="0.02" fromto="0.5 1.52 0.8 5.5 1.52 0.8" rgba="0.55 0.38 0.22 1"/>
    </body>
  </worldbody>
</mujoco>
