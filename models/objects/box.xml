<!-- Box (grasp study object 3, report section 3.3): a cardboard box 120 x 80 x 60 mm
     (a tea box) of 0.15 kg, so density 260 kg/m^3. It stands on one of its long narrow faces
     (120 x 60 mm down, 80 mm tall), so that a hand from above can span its 60 mm width.
     Frame: origin at the centre of the bottom face, z up, the 120 mm edges along x. -->
<mujoco model="box">
  <worldbody>
    <body name="box">
      <freejoint name="box_free"/>
      <geom name="body" type="box" size="0.06 0.03 0.04" pos="0 0 0.04" density="260.417" rgba="0.95 0.75 0.2 1"/>
      <site name="center" pos="0 0 0.04"/>
      <site name="top_center" pos="0 0 0.08"/>
      <site name="corner_xnynzn" pos="-0.06 -0.03 0"/>
      <site name="corner_xnynzp" pos="-0.06 -0.03 0.08"/>
      <site name="corner_xnypzn" pos="-0.06 0.03 0"/>
      <site name="corner_xnypzp" pos="-0.06 0.03 0.08"/>
      <site name="corner_xpynzn" pos="0.06 -0.03 0"/>
      <site name="corner_xpynzp" pos="0.06 -0.03 0.08"/>
      <site name="corner_xpypzn" pos="0.06 0.03 0"/>
      <site name="corner_xpypzp" pos="0.06 0.03 0.08"/>
    </body>
  </worldbody>
</mujoco>
