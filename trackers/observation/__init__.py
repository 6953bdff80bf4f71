"""Observation models of the report's hand tracker (section 3.1.2): edges along contour
normals, chamfer matching, skin colour and silhouettes, and their fusion."""
