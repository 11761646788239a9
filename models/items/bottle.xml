<mujoco model="item_bottle">
  <!-- Bottle (0.5 l): body radius 3.5 cm x 17 cm, neck radius 1.4 cm x 6 cm, total height 23 cm.
       Body "item" has its origin at the bottom centre; geom "body" carries the class texture,
       other geoms keep their rgba. The scene builder reads the geoms of body "item" from this
       file (the one source of truth for item sizes); the free joint and floor are only here
       so the file loads and steps on its own. -->
  <compiler angle="degree"/>
  <option integrator="implicitfast"/>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1" rgba="0.6 0.6 0.6 1"/>
    <light pos="0 0 2" dir="0 0 -1"/>
    <body name="item" pos="0 0 0.001">
      <freejoint/>
      <geom name="body" type="cylinder" size="0.035 0.085" pos="0 0 0.085" mass="0.5" rgba="0.8 0.9 0.8 1"/>
      <geom name="neck" type="cylinder" size="0.014 0.03" pos="0 0 0.20" mass="0.02" rgba="0.95 0.95 0.95 1"/>
    </body>
  </worldbody>
</mujoco>
