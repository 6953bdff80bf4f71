<!-- A static board (no joint: fixed in the world) for the hand occlusion family: 24 cm wide, 12 cm
     tall, 1 cm thick, its frame at the board's centre, facing -x (the cameras of the rigid-hand
     scenes). -->
<mujoco model="occluder">
  <worldbody>
    <body name="board">
      <geom name="board" type="box" size="0.005 0.12 0.06" rgba="0.3 0.4 0.8 1"/>
      <site name="top_centre" pos="0 0 0.06"/>
    </body>
  </worldbody>
</mujoco>
