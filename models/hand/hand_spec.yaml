# The 26-DOF hand of the GRASP D3 report (section 3.1.1.3, Figures 3.5-3.7): data only.
# Read by sim/hand (the simulated MuJoCo hand, models/hand/hand.xml is generated from it) and,
# later, by the tracker's quadric hand model. Units: metres, degrees.
#
# Frame of the hand (a right hand): origin at the centre of the wrist end of the palm,
# x distal (towards the fingers), y radial (towards the thumb), z = x cross y, dorsal (out of
# the back of the hand). Digit frames: x along the digit, y the flexion axis (positive
# flexion curls the digit towards the palm, -z), z the abduction axis.
#
# Quadrics (38; the report's figure shows 35 and does not list them): palm 3 (a truncated
# elliptic cylinder closed by two half-ellipsoids) and, for each of the 5 digits, 7: a
# sphere where the digit meets the palm, three truncated cones (one per segment), the two
# inter-segment joint spheres and the tip sphere.
#
# Sources.
#  [B92]  Buchholz, Armstrong, Goldstein (1992), "Anthropometric data for describing the
#         kinematics of the human hand", Ergonomics 35(3): segment lengths as fractions of
#         hand length (wrist crease to middle fingertip).
#  [G89]  Gordon et al. (1989), "1988 Anthropometric survey of U.S. Army personnel"
#         (ANSUR): 50th-percentile hand length 0.189 m (men) / 0.175 m (women), hand breadth
#         at the metacarpals 0.087 m / 0.077 m, digit joint breadths.
#  [A65]  American Academy of Orthopaedic Surgeons (1965), "Joint motion: method of
#         measuring and recording": active ranges of motion.
#  [D07]  Dragulescu et al. (2007), "3D active workspace of human hand anatomical model",
#         BioMed Eng OnLine 6:15 (cited by the report): the same DH structure (2 DOF at the
#         base of each digit, 1 DOF at each inter-segment joint). Its numeric tables could
#         not be retrieved for this build; the numbers below come from [B92], [G89], [A65].
#  [est]  our estimate where no table gives the value (stated next to it).
schema_version: 1
name: nominal_adult_hand
side: right
hand_length_m: 0.185          # [G89] between the men's and women's medians
palm:
  length_m: 0.085             # wrist crease to the middle MCP: (1 - 0.544) HL, the middle finger's phalanges being 0.544 HL [B92]
  half_width_m: 0.042         # y semi-axis: hand breadth 0.084 m [G89]
  half_thickness_m: 0.015     # z semi-axis: palm thickness 0.030 m at the metacarpals [G89]
  cap_length_m: 0.012         # x semi-axis of each closing half-ellipsoid [est]
  mass_kg: 0.30               # hand without fingers [est: 0.58 % body mass (Dempster) minus digits]
digits:
  # base_m: where the digit meets the palm (centre of its base sphere), hand frame; the
  #   finger MCPs lie on an arc through the middle MCP at palm.length_m [est, from hand photos].
  # rest_deg: rest orientation of the digit frame, intrinsic z (yaw, splay) then x (roll).
  # lengths_m: the three segments (finger: proximal, middle, distal phalanx; thumb:
  #   metacarpal, proximal, distal phalanx) from [B92] times hand_length_m. [B92] measures the
  #   distal segment from the last joint to the end of the fingertip; here it ends at the
  #   centre of the tip sphere, so it is [B92]'s length less the tip radius and the digit ends
  #   (the tip sphere's far side, the keypoint <digit>_tip_end) where [B92] puts the fingertip.
  #   With the full [B92] length the middle finger ended 7.8 mm beyond hand_length_m (4 %)
  #   and the thumb 9 mm beyond its [B92] length.
  # radii_m: sphere radii at the base, the two inter-segment joints and the tip
  #   (half the joint breadths of [G89], tip [est]).
  # limits_deg: abduction (about z, + radial), base flexion, joint 1 and joint 2 flexion [A65].
  thumb:
    base_m: [0.022, 0.028, -0.006]   # trapeziometacarpal joint [est: from palm geometry]
    rest_deg: [50.0, -70.0]          # points distal-radial, pronated towards the palm [est]
    lengths_m: [0.0464, 0.0363, 0.0202]   # [B92] 0.251, 0.196, 0.158 HL (distal: 0.0292 less the tip radius)
    radii_m: [0.0125, 0.0110, 0.0100, 0.0090]
    limits_deg: {abduction: [-15, 80], flexion0: [-15, 50], flexion1: [-10, 60], flexion2: [-15, 80]}
    # abduction up to 80: [A65] gives 70 deg of CMC palmar abduction from the thumb beside the
    # index; our rest frame already turns 50 deg radially, and 80 [est] lets the tip oppose the
    # fingers behind an 80 mm cup (60 could not reach below its rim: checked by forward kinematics)
  index:
    base_m: [0.083, 0.026, 0.0]
    rest_deg: [6.0, 0.0]
    lengths_m: [0.0453, 0.0265, 0.0104]   # [B92] 0.245, 0.143, 0.097 HL (distal: 0.0179 less the tip radius)
    radii_m: [0.0105, 0.0095, 0.0085, 0.0075]
    limits_deg: {abduction: [-20, 20], flexion0: [-20, 90], flexion1: [0, 110], flexion2: [-5, 90]}
  middle:
    base_m: [0.086, 0.008, 0.0]
    rest_deg: [1.0, 0.0]
    lengths_m: [0.0492, 0.0315, 0.0122]   # [B92] 0.266, 0.170, 0.108 HL (distal: 0.0200 less the tip radius)
    radii_m: [0.0108, 0.0098, 0.0088, 0.0078]
    limits_deg: {abduction: [-20, 20], flexion0: [-20, 90], flexion1: [0, 110], flexion2: [-5, 90]}
  ring:
    base_m: [0.082, -0.010, 0.0]
    rest_deg: [-4.0, 0.0]
    lengths_m: [0.0451, 0.0305, 0.0125]   # [B92] 0.244, 0.165, 0.107 HL (distal: 0.0198 less the tip radius)
    radii_m: [0.0100, 0.0090, 0.0082, 0.0073]
    limits_deg: {abduction: [-20, 20], flexion0: [-20, 90], flexion1: [0, 110], flexion2: [-5, 90]}
  little:
    base_m: [0.074, -0.027, 0.0]
    rest_deg: [-10.0, 0.0]
    lengths_m: [0.0377, 0.0216, 0.0107]   # [B92] 0.204, 0.117, 0.093 HL (distal: 0.0172 less the tip radius)
    radii_m: [0.0090, 0.0080, 0.0073, 0.0065]
    limits_deg: {abduction: [-20, 30], flexion0: [-20, 90], flexion1: [0, 110], flexion2: [-5, 90]}
digit_mass_kg: 0.015          # per digit [est]
skin_rgb: [0.87, 0.68, 0.57]  # nominal skin tone [est]
