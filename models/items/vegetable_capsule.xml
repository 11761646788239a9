<mujoco model="item_vegetable_capsule">
  <!-- Long vegetable lying down (cucumber, carrot, zucchini, leek, banana): radius 2 cm, length 20 cm.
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
      <geom name="body" type="capsule" size="0.02 0.08" pos="0 0 0.02" euler="0 90 0" mass="0.25" rgba="0.2 0.6 0.2 1"/>
    </body>
  </worldbody>
</mujoco>
