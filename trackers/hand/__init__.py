"""The tracker's hand: the specification, its forward kinematics, and the quadric model."""
