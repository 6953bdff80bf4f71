<!-- Cylinder (grasp study object 2, report section 3.3): a wooden cylinder 60 mm in
     diameter and 120 mm tall; beech-like density 700 kg/m^3 gives 0.24 kg.
     Frame: origin at the centre of the bottom face, z along the axis. -->
<mujoco model="cylinder">
  <worldbody>
    <body name="cylinder">
      <freejoint name="cylinder_free"/>
      <geom name="body" type="cylinder" size="0.03 0.06" pos="0 0 0.06" density="700" rgba="0.2 0.45 0.8 1"/>
      <site name="center" pos="0 0 0.06"/>
      <site name="bottom_center" pos="0 0 0"/>
      <site name="top_center" pos="0 0 0.12"/>
    </body>
  </worldbody>
</mujoco>
