# Failure family: legs crossing in the image. The person walks on the spot turned by 0..90
# degrees from the camera; seen from the side the legs pass in front of each other (the ICRA
# paper: tracking fails when one leg hides the other). One sequence per yaw.
schema_version: 1
kind: set
name: legs_crossing
description: Walking on the spot at 0..90 degrees to the camera, so that the legs cross and hide each other.
base: ../body/wave.yaml
cases:
  - name: walk
    set:
      duration_s: 5.0
      subject.motions: [{type: stance, duration_s: 0.5}, {type: walk_on_spot, duration_s: 4.5, rate_hz: 1.2}]
grid:
  subject.yaw_deg: [0, 30, 60, 75, 90]
