"""Motion programs: what drives a subject over time (grasps now; body motions later)."""
