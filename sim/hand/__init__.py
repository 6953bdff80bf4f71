"""The simulated hand: specification, participants, kinematics and MJCF (report 3.1.1.3)."""
