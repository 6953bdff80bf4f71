"""Shape retrieval with the report's matcher and its baselines (GRASP D3 report section 2.2),
the bull's-eye score, and open-contour matching with joint transfer.

Methods (:data:`METHODS`), each ``prepare(contour) -> features`` and ``distance(a, b)``:

- ``elastic``: the report's method here: non-uniform samples with the turning-angle
  descriptor (:mod:`.descriptor`), cyclic elastic DP (:mod:`.matching`), and the distance
  ``DP + GEOMETRY_WEIGHT x similarity residual`` of the matched samples
  (:func:`.matching.similarity_residual`);
- ``elastic_uniform``: the same with evenly spaced samples (the ablation of the sampling);
- ``elastic_local``: the DP distance alone (the ablation of the geometry term);
- ``idsc``: inner-distance shape context on 100 even points, the same DP over chi-squared
  costs (:mod:`.idsc`);
- ``hu``: OpenCV's ``matchShapes`` on the contour (Hu moments, ``CONTOURS_MATCH_I1``);
- ``shape_context``: OpenCV's ``ShapeContextDistanceExtractor`` on 60 even points, with its
  rotation invariance switched on (off by default; the sets hold rotated views), its other
  settings the defaults (it costs about 8 ms a pair at 60 points, 23 ms at 100).

Distance matrices are symmetrised: entry (a, b) is computed once, for a < b, and mirrored
(the DP's cyclic search runs over the second contour's starts only, so the two orders can
differ slightly; one order halves the work).
"""

from __future__ import annotations

import cv2
import numpy as np

from . import idsc
from .contour import nearest_index, resample
from .descriptor import cut, descriptor_distance, sample
from .matching import Match, match_closed, match_open, similarity_residual

#: weight of the matched samples' similarity residual (0..1) against the DP distance (0..1, a
#: good match 0.02-0.05). Chosen on the testbed's sets (bull's-eye, hand / body, non-uniform
#: samples): 0 gives 72.3 / 66.8 %, 0.4 gives 76.2 / 79.0 %, 0.8-3.2 all 77.7-78.2 / 81.7-82.3 %,
#: 1.0 gives 77.8 / 82.3 %; a plateau, not a tuned peak.
GEOMETRY_WEIGHT = 1.0


def with_geometry(match: Match, a_points, b_points, weight: float = GEOMETRY_WEIGHT) -> Match:
    """``match`` with its distance raised by ``weight`` x the similarity residual of the matched
    points (``a_points``, ``b_points``: the two contours' sample positions, indexed by the
    match's pairs)."""
    if weight == 0 or len(match.pairs) < 2:
        return match
    pr = match.pairs
    r = similarity_residual(np.asarray(a_points)[pr[:, 0]], np.asarray(b_points)[pr[:, 1]])
    return Match(match.distance + weight * r, pr, match.start, match.end)


class Elastic:
    name = "elastic"
    weight = GEOMETRY_WEIGHT

    def prepare(self, contour):
        return sample(contour)

    def distance(self, a, b) -> float:
        C = descriptor_distance(a.descriptors, b.descriptors)
        if self.weight == 0:
            return match_closed(C, pairs=False).distance
        return with_geometry(match_closed(C), a.points, b.points, self.weight).distance


class ElasticUniform(Elastic):
    """The ablation of the report's non-uniform sampling: the same number of samples, evenly
    spaced."""

    name = "elastic_uniform"

    def prepare(self, contour):
        return sample(contour, uniform=True)


class ElasticLocal(Elastic):
    """The ablation of the geometry term: the DP distance of the local descriptors alone."""

    name = "elastic_local"
    weight = 0.0


class InnerDistance:
    name = "idsc"

    def prepare(self, contour):
        return idsc.descriptors(resample(contour, 100))

    def distance(self, a, b) -> float:
        return match_closed(idsc.chi2_costs(a, b), pairs=False).distance


class HuMoments:
    name = "hu"

    def prepare(self, contour):
        return np.round(np.asarray(contour)).astype(np.int32).reshape(-1, 1, 2)

    def distance(self, a, b) -> float:
        return float(cv2.matchShapes(a, b, cv2.CONTOURS_MATCH_I1, 0.0))


class ShapeContext:
    name = "shape_context"

    def __init__(self):
        self._sc = None

    def prepare(self, contour):
        return resample(contour, 60).astype(np.float32).reshape(-1, 1, 2)

    def distance(self, a, b) -> float:
        if self._sc is None:
            self._sc = cv2.createShapeContextDistanceExtractor()
            self._sc.setRotationInvariant(True)
        return float(self._sc.computeDistance(a, b))


METHODS = {m.name: m for m in (Elastic, ElasticUniform, ElasticLocal, InnerDistance, HuMoments, ShapeContext)}


def distance_rows(method, feats, rows, columns=None) -> np.ndarray:
    """Distances of ``rows`` (indices into ``feats``) to every feature (or ``columns``, a
    second list of features); with one list, only the columns after each row (the rest nan)."""
    cols = feats if columns is None else columns
    out = np.full((len(rows), len(cols)), np.nan)
    for r, i in enumerate(rows):
        for j in range(len(cols)):
            if columns is None and j <= i:
                continue
            out[r, j] = method.distance(feats[i], cols[j])
    return out


def symmetric(upper: np.ndarray) -> np.ndarray:
    """The full matrix from :func:`distance_rows`' upper triangles (diagonal 0)."""
    d = np.where(np.isnan(upper), 0.0, upper)
    d = np.triu(d, 1)
    return d + d.T


def bullseye(D, labels) -> tuple[float, np.ndarray]:
    """The bull's-eye score of distance matrix ``D`` (queries x gallery, the gallery's labels
    ``labels``; for a square matrix the query is in the gallery, as in the MPEG-7 protocol):
    per query, the share of its class among its 2 x class-size nearest, over the class size.
    Returns the mean and the per-query scores. Ties are broken by gallery order."""
    D = np.asarray(D, float)
    if D.shape != (len(labels), len(labels)):
        raise ValueError(f"bullseye: expected a square matrix of {len(labels)} shapes, got {D.shape}")
    return bullseye_queries(D, labels, labels)


def bullseye_queries(D, query_labels, gallery_labels) -> tuple[float, np.ndarray]:
    """:func:`bullseye` with separate query and gallery labels (queries not in the gallery:
    the class size is the gallery's)."""
    gl = np.asarray(gallery_labels)
    scores = np.empty(len(D))
    for q, (row, lab) in enumerate(zip(np.asarray(D, float), query_labels)):
        size = int((gl == lab).sum())
        top = np.argsort(row, kind="stable")[:2 * size]
        scores[q] = (gl[top] == lab).sum() / size
    return float(scores.mean()), scores


#: samples per contour for open-contour matching: denser than retrieval's (32-160, set by the
#: shape's complexity), as the correspondences place joints along the outline (measured on the
#: hand set: the matched ends fall 12-25 px off with the retrieval sampling, about one sample
#: spacing)
OPEN_SAMPLES = 200


#: the geometry term's weight in open-closed matching: off. Measured on the testbed's sets (the
#: posture whose prototypes fit best, hand / body): weight 0 gives 55.4 / 74.6 %, 0.5 gives
#: 61.6 / 67.5 %, 1 gives 61.6 / 65.9 %, 2 gives 60.7 / 62.7 %: what it gains on the hands it
#: loses, and more, on the bodies' arm and leg prototypes.
OPEN_GEOMETRY_WEIGHT = 0.0


def open_sampling(contour):
    """A closed contour sampled for open-contour matching (:data:`OPEN_SAMPLES`)."""
    return sample(contour, count=OPEN_SAMPLES)


def prototype(contour, start_point, end_point, joints=None):
    """An open prototype: the shorter part of ``contour`` between the contour points nearest
    ``start_point`` and ``end_point`` (run counter-clockwise), sampled as its parent
    (:func:`open_sampling`), with the
    ``joints`` (name -> (x, y)) that lie on it as (name, sample index) pairs."""
    parent = open_sampling(contour)
    s = np.asarray(parent.positions)
    i0, i1 = nearest_index(parent.points, [start_point, end_point])
    if (s[i1] - s[i0]) % parent.perimeter > parent.perimeter / 2:
        i0, i1 = i1, i0
    part = cut(parent, s[i0], s[i1])
    marks = []
    for name, xy in (joints or {}).items():
        k = int(nearest_index(part.points, [xy])[0])
        marks.append((name, k))
    return part, marks


def match_prototype(part, target_sampled, weight: float | None = None):
    """Open-closed match of a prototype against a closed contour sampled by
    :func:`open_sampling`; ``weight`` of the geometry term (:func:`with_geometry`) of the
    matched part, by default :data:`OPEN_GEOMETRY_WEIGHT`."""
    m = match_open(descriptor_distance(part.descriptors, target_sampled.descriptors))
    return with_geometry(m, part.points, target_sampled.points, OPEN_GEOMETRY_WEIGHT if weight is None else weight)


def transfer(match, marks, target_sampled) -> dict:
    """The prototype's marked samples carried onto the target's samples through the match's
    correspondences: name -> (x, y)."""
    pairs = match.pairs
    out = {}
    for name, i in marks:
        js = pairs[pairs[:, 0] == i, 1]
        if len(js):
            out[name] = target_sampled.points[int(js[len(js) // 2])].tolist()
    return out
