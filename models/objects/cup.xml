<!-- Cup with handle (grasp study object 1, report section 3.3).
     A ceramic mug: outer diameter 80 mm, height 95 mm, wall 4 mm, base 6 mm, handle 12 mm
     thick reaching 30 mm out. Density 2400 kg/m^3 (ceramic) gives a mass of about 0.32 kg,
     typical of a 300 ml mug. Frame: origin at the centre of the base's underside, z up,
     handle along +x. The wall is 24 boxes on a ring (their outer corners lie on the 40 mm
     circle); keypoint sites are named after what they mark. -->
<mujoco model="cup">
  <worldbody>
    <body name="cup">
      <freejoint name="cup_free"/>
      <geom name="base" type="cylinder" size="0.037 0.003" pos="0 0 0.003" density="2400" rgba="0.85 0.22 0.16 1"/>
      <replicate count="24" euler="0 0 15">
        <geom name="wall" type="box" size="0.002 0.00524 0.0475" pos="0.038 0 0.0475" density="2400" rgba="0.85 0.22 0.16 1"/>
      </replicate>
      <geom name="handle_top" type="capsule" fromto="0.039 0 0.078 0.062 0 0.072" size="0.006" density="2400" rgba="0.85 0.22 0.16 1"/>
      <geom name="handle_side" type="capsule" fromto="0.062 0 0.072 0.066 0 0.032" size="0.006" density="2400" rgba="0.85 0.22 0.16 1"/>
      <geom name="handle_bottom" type="capsule" fromto="0.066 0 0.032 0.039 0 0.024" size="0.006" density="2400" rgba="0.85 0.22 0.16 1"/>
      <site name="center" pos="0 0 0.0475"/>
      <site name="bottom_center" pos="0 0 0"/>
      <site name="rim_center" pos="0 0 0.095"/>
      <site name="rim_front" pos="-0.04 0 0.095"/>
      <site name="handle" pos="0.066 0 0.052"/>
    </body>
  </worldbody>
</mujoco>
