<mujoco model="item_bag">
  <!-- Bag (bagged produce, carton of yoghurt pots): 18 x 8 x 24 cm with a sealed top strip.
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
      <geom name="body" type="box" size="0.09 0.04 0.11" pos="0 0 0.11" mass="0.5" rgba="0.9 0.8 0.5 1"/>
      <geom name="seal" type="box" size="0.09 0.01 0.01" pos="0 0 0.23" mass="0.01" rgba="0.95 0.95 0.95 1"/>
    </body>
  </worldbody>
</mujoco>
