<mujoco model="item_can">
  <!-- Can / tub (yoghurt, sour cream): radius 3.3 cm, height 12 cm.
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
      <geom name="body" type="cylinder" size="0.033 0.06" pos="0 0 0.06" mass="0.4" rgba="0.8 0.8 0.8 1"/>
    </body>
  </worldbody>
</mujoco>
