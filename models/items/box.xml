<mujoco model="item_box">
  <!-- Carton (1 l juice / milk / oat drink): 7 x 7 x 20 cm.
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
      <geom name="body" type="box" size="0.035 0.035 0.10" pos="0 0 0.10" mass="1.05" rgba="0.9 0.9 0.9 1"/>
    </body>
  </worldbody>
</mujoco>
