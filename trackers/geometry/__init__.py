"""Projective geometry of the tracker's models: quadrics, conics, projection, occlusion."""
