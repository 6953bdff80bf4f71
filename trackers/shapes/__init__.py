"""Elastic, partial, scale-invariant contour matching (GRASP D3 report section 2.2): contours
from segmentations, a local descriptor, non-uniform sampling, dynamic-programming matching of
closed and open contours, and the inner-distance shape context baseline."""
