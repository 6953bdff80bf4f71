# The humanoid of the body-tracking scenes (GRASP D3 report section 2.1 and its attached ICRA
# paper [FHD09]): data only. Read by sim/humanoid (the MuJoCo body) and, later, by the body
# tracker (its mass-spring and cylinder models). Units: metres (as fractions of body height
# where marked *_h), degrees.
#
# Shape. Every segment is a capsule whose cylindrical part is the cylinder of the paper's
# cylinder model (two per limb, two for the torso, one for the head: 11 cylinders), so the
# tracker's projection of that model can be checked against the rendered silhouette; the
# hands and feet are boxes.
#
# Frame of the person: origin on the floor between the feet, x forward (the way the person
# faces), y to the person's left, z up. Joint angles are zero in the upright stance with the
# arms hanging and the palms facing the thighs.
#
# Sources.
#  [W09]  Winter (2009), "Biomechanics and Motor Control of Human Movement", 4th ed., Fig. 4.1
#         (after Drillis and Contini 1966): joint heights and segment lengths as fractions
#         of body height H.
#  [G89]  Gordon et al. (1989), ANSUR: circumferences of upper arm, forearm, thigh, calf and
#         neck, head breadth and length, hand breadth, for the 50th percentile.
#  [A65]  American Academy of Orthopaedic Surgeons (1965), "Joint motion": ranges of motion.
#  [est]  our estimate where no table gives the value (stated next to it).
schema_version: 1
name: nominal_adult
heights_h:                    # joint centres above the floor, fractions of H [W09]
  head_top: 1.000
  neck: 0.818                 # base of the neck, at shoulder (acromion) height
  waist: 0.630                # where the two-part torso bends [est: at elbow height, about the navel]
  pelvis: 0.530               # hip joint (greater trochanter) height; the lower torso's bottom
  knee: 0.285
  ankle: 0.039
widths_h:
  shoulder_half: 0.110        # shoulder joint centre from the mid-line (biacromial 0.259 H [W09], joint inside the acromion [est])
  hip_half: 0.051             # hip joint centre from the mid-line [est: 0.191 H hip breadth [W09], joints 0.10 H apart]
lengths_h:
  upper_arm: 0.188            # shoulder - elbow: 0.818 - 0.630 [W09]
  forearm: 0.145              # elbow - wrist: 0.630 - 0.485 [W09]
  hand: 0.108                 # wrist - finger tip [W09]
  foot: 0.152                 # heel - toe [W09]
  head: 0.130                 # chin - top of the head [W09]; the neck fills 0.818 .. 0.870
radii_h:                      # capsule radii, fractions of H, before the build factor [G89 circumference / 2 pi / 1.75 m]
  head: 0.050                 # head breadth 0.155 m / 2 / 1.75 m = 0.044, plus hair [est]
  neck: 0.032                 # neck circumference 0.37 m
  upper_torso: 0.075          # a round torso: between half the chest depth and half its breadth [est]
  lower_torso: 0.070
  upper_arm: 0.025            # upper arm circumference 0.30 m (less the deltoid bulge [est])
  forearm: 0.021              # forearm circumference 0.26 m, tapering to the wrist [est: mean]
  thigh: 0.045                # thigh circumference 0.56 m, tapering to the knee [est: mean]
  shank: 0.031                # calf circumference 0.37 m, tapering to the ankle [est: mean]
box_h:                        # half extents of the hand and foot boxes, fractions of H
  hand: [0.054, 0.025, 0.010] # along the hand, across the palm (breadth 0.084 m [G89]), thickness [est]
  foot: [0.076, 0.030, 0.020] # half the foot length [W09], half the foot breadth [G89], ankle height [W09]
limits_deg:                   # [A65]; signs: + is flexion, abduction (away from the mid-line), or turning left
  waist: {flexion: [-25, 80], lateral: [-35, 35], twist: [-45, 45]}
  neck: {flexion: [-50, 60], lateral: [-45, 45], twist: [-80, 80]}
  shoulder: {flexion: [-50, 180], abduction: [-60, 180], rotation: [-90, 90]}
  elbow: {flexion: [0, 145]}
  wrist: {flexion: [-70, 80], deviation: [-20, 30]}
  hip: {flexion: [-20, 120], abduction: [-30, 45], rotation: [-45, 45]}
  knee: {flexion: [0, 140]}
  ankle: {flexion: [-20, 50], inversion: [-25, 35]}
mass_kg_per_h3: 12.8          # body mass / H^3 (70 kg at 1.75 m) [est]
persons:                      # the synthetic people of the body scenes
  - {height_m: 1.75, build: 1.00, skin_rgb: [0.87, 0.68, 0.57], top_rgb: [0.20, 0.30, 0.60], bottom_rgb: [0.15, 0.15, 0.20], pattern: plain, sleeves: long}
  - {height_m: 1.62, build: 0.92, skin_rgb: [0.62, 0.45, 0.34], top_rgb: [0.75, 0.20, 0.20], bottom_rgb: [0.30, 0.30, 0.35], pattern: stripes, sleeves: short}
  - {height_m: 1.88, build: 1.12, skin_rgb: [0.95, 0.80, 0.70], top_rgb: [0.25, 0.55, 0.30], bottom_rgb: [0.40, 0.30, 0.20], pattern: checks, sleeves: long}
  - {height_m: 1.70, build: 1.05, skin_rgb: [0.40, 0.28, 0.22], top_rgb: [0.85, 0.80, 0.30], bottom_rgb: [0.10, 0.20, 0.40], pattern: plain, sleeves: short}
  - {height_m: 1.80, build: 0.95, skin_rgb: [0.78, 0.58, 0.45], top_rgb: [0.55, 0.55, 0.55], bottom_rgb: [0.20, 0.20, 0.20], pattern: stripes, sleeves: long}
