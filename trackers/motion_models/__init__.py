"""Learned motion models of the report's section 3.2 (conditional RBMs for grasp trajectories)."""
