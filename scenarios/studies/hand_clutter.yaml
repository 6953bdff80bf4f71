# Hand failure family (report 3.1.5): clutter. The rigid hand before a cluttered wall with 0 to 40
# items (edges that are not the hand's), as in the report's cluttered-background experiment.
schema_version: 1
kind: set
name: hand_clutter
description: The rigid hand before a textured wall with 0 to 40 clutter columns rising behind it, three layouts each.
base: ../tracking/white_rigid.yaml
cases:
  - name: clutter
    set: {duration_s: 3.0, rig.size_px: [512, 384], rig.focal_px: 550, scene.background.type: clutter,
          scene.background.distance_m: 0.8, scene.floor_color_rgb: [0.5, 0.5, 0.5], scene.lighting.ambient: 0.4,
          subject.motion.rotation_deg: [20, 20, 25], scene.background.clutter_height_m: [0.6, 1.6]}
grid:
  scene.background.clutter_count: [0, 10, 20, 40]
  seed: [0, 1, 2]  # three clutter layouts per count (the layout is drawn from the scenario's seed)
