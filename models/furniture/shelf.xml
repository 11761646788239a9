<mujoco model="shelf">
  <!-- Store container: a solid display cabinet 1.0 x 0.5 m, top surface at 0.70 m, on which one
       class's items stand (5-9 examples in the paper's simulation). One solid box, so the
       range sensors and collisions see it and the render stays cheap. -->
  <compiler angle="degree"/>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1" rgba="0.6 0.6 0.6 1"/>
    <light pos="0 0 3" dir="0 0 -1"/>
    <body name="container" pos="0 0 0">
      <geom name="cabinet" type="box" size="0.5 0.25 0.35" pos="0 0 0.35" rgba="0.75 0.72 0.66 1"/>
    </body>
  </worldbody>
</mujoco>
