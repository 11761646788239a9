<mujoco model="wall">
  <!-- Walls of a room: 0.15 m thick, 2.5 m high. Body "wall" is a 4 m straight segment; body
       "doorway" is a 2.0 m wide opening (two 1 m jambs and a lintel above 2.1 m). The scene
       builder takes thickness, height, door width and lintel height from these geoms and
       stretches segments to the room size. -->
  <compiler angle="degree"/>
  <worldbody>
    <geom name="floor" type="plane" size="4 4 0.1" rgba="0.6 0.6 0.6 1"/>
    <light pos="0 0 4" dir="0 0 -1"/>
    <body name="wall" pos="0 -2 0">
      <geom name="segment" type="box" size="2.0 0.075 1.25" pos="0 0 1.25" rgba="0.85 0.85 0.8 1"/>
    </body>
    <body name="doorway" pos="0 2 0">
      <geom name="jamb_left" type="box" size="0.5 0.075 1.25" pos="-1.5 0 1.25" rgba="0.85 0.85 0.8 1"/>
      <geom name="jamb_right" type="box" size="0.5 0.075 1.25" pos="1.5 0 1.25" rgba="0.85 0.85 0.8 1"/>
      <geom name="lintel" type="box" size="1.0 0.075 0.2" pos="0 0 2.3" rgba="0.85 0.85 0.8 1"/>
    </body>
  </worldbody>
</mujoco>
