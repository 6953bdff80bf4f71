<!-- Matchbox-like item (grasp study object 4, report section 3.3): the standard European
     matchbox, 53 x 36 x 16 mm, 15 g full.
     Frame: origin at the centre of the bottom face, z up. -->
<mujoco model="matchbox">
  <worldbody>
    <body name="matchbox">
      <freejoint name="matchbox_free"/>
      <geom name="body" type="box" size="0.0265 0.018 0.008" pos="0 0 0.008" density="491.352" rgba="0.3 0.6 0.3 1"/>
      <site name="center" pos="0 0 0.008"/>
      <site name="top_center" pos="0 0 0.016"/>
      <site name="corner_xnynzn" pos="-0.0265 -0.018 0"/>
      <site name="corner_xnynzp" pos="-0.0265 -0.018 0.016"/>
      <site name="corner_xnypzn" pos="-0.0265 0.018 0"/>
      <site name="corner_xnypzp" pos="-0.0265 0.018 0.016"/>
      <site name="corner_xpynzn" pos="0.0265 -0.018 0"/>
      <site name="corner_xpynzp" pos="0.0265 -0.018 0.016"/>
      <site name="corner_xpypzn" pos="0.0265 0.018 0"/>
      <site name="corner_xpypzp" pos="0.0265 0.018 0.016"/>
    </body>
  </worldbody>
</mujoco>
