# Hand failure family (report 3.1.5): occlusion by an object. A static board (occluder.xml, fixed
# in the world) stands 22 cm in front of the moving hand, between it and the cameras, so low or
# high that it hides none of the hand, its wrist, its palm, or most of it. The board's file is
# given relative to the base scenario (objects' files are).
schema_version: 1
kind: set
name: hand_occlusion
description: A static board between the cameras and the rigid hand hides none, the wrist, the palm or most of it.
base: ../tracking/white_rigid.yaml
cases:
  - {name: occl_none, set: {duration_s: 3.0, rig.size_px: [512, 384], rig.focal_px: 550}}
  - {name: occl_wrist, set: {duration_s: 3.0, rig.size_px: [512, 384], rig.focal_px: 550,
                             objects: [{type: mjcf, file: ../studies/occluder.xml, name: board, position_m: [-0.22, 0.0, 0.93]}]}}
  - {name: occl_palm, set: {duration_s: 3.0, rig.size_px: [512, 384], rig.focal_px: 550,
                            objects: [{type: mjcf, file: ../studies/occluder.xml, name: board, position_m: [-0.22, 0.0, 0.96]}]}}
  - {name: occl_most, set: {duration_s: 3.0, rig.size_px: [512, 384], rig.focal_px: 550,
                            objects: [{type: mjcf, file: ../studies/occluder.xml, name: board, position_m: [-0.22, 0.0, 1.00]}]}}
