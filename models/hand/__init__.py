"""The 26-DOF hand: its specification (:mod:`models.hand.spec`) and forward kinematics
(:mod:`models.hand.kinematics`), read by the simulated hand and the tracker's quadric hand."""
