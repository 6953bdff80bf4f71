"""The humanoid: its specification, joints and the body models of the ICRA paper
(:mod:`models.humanoid.spec`)."""
