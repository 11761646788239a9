<mujoco model="table">
  <!-- Lab table, 1.6 x 0.8 m, top surface at 0.75 m; four legs. Geom "cloth" is the optional
       dark table cloth (as in the paper's real-robot lab): a box over the top that hangs down
       the sides to 0.15 m above the floor, low enough for the robot's range sensors (0.3 m); the scene builder drops it when the task turns cloth off. Items stand on
       the highest surface (cloth top 0.755 m, or table top 0.75 m). -->
  <compiler angle="degree"/>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1" rgba="0.6 0.6 0.6 1"/>
    <light pos="0 0 3" dir="0 0 -1"/>
    <body name="table" pos="0 0 0">
      <geom name="top" type="box" size="0.8 0.4 0.02" pos="0 0 0.73" rgba="0.62 0.45 0.28 1"/>
      <geom name="leg_0" type="cylinder" size="0.025 0.355" pos="0.74 0.34 0.355" rgba="0.3 0.3 0.3 1"/>
      <geom name="leg_1" type="cylinder" size="0.025 0.355" pos="-0.74 0.34 0.355" rgba="0.3 0.3 0.3 1"/>
      <geom name="leg_2" type="cylinder" size="0.025 0.355" pos="0.74 -0.34 0.355" rgba="0.3 0.3 0.3 1"/>
      <geom name="leg_3" type="cylinder" size="0.025 0.355" pos="-0.74 -0.34 0.355" rgba="0.3 0.3 0.3 1"/>
      <geom name="cloth" type="box" size="0.82 0.42 0.3025" pos="0 0 0.4525" rgba="0.07 0.07 0.09 1"/>
    </body>
  </worldbody>
</mujoco>
