"""The layer both sides of the testbed stand on: the simulator (:mod:`sim`) and the trackers
(:mod:`trackers`) read the same model descriptions from here, so a change to the hand's
kinematics or to the lens model changes both at once and projection can be validated exactly.

- :mod:`models.camera`: the one camera and lens model (OpenCV convention, its fold-back
  radius, stereo rigs and rectification, rig presets, the conversion to and from MuJoCo).
- :mod:`models.hand`: the 26-DOF hand specification (``hand/hand_spec.yaml``) and its
  forward kinematics; ``hand/hand.xml`` is the nominal MJCF generated from it.
- :mod:`models.humanoid`: the humanoid specification (``humanoid/humanoid_spec.yaml``), its
  joints, the 16 points of the mass-spring model and the 11 cylinders; ``humanoid/external/``
  holds keypoint mappings of other MuJoCo humanoids.
- :mod:`models.objects`: the study's objects (``objects/*.xml``).
- :mod:`models.specfile`: checked reading of these files (errors name the file and field).

Rule (tests/test_architecture.py): ``models`` imports neither ``sim`` nor ``trackers``.
"""

from pathlib import Path

#: The folder of the model data files (this package's own folder).
MODELS_DIR = Path(__file__).resolve().parent
