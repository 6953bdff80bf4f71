"""Finger synergies: the 20 joint angles of a grasping hand in fewer dimensions (report section
3.1.5: "the dimensionality of the hand model could be reduced"; Santello, Flanders and Soechting
1998 found two principal components carry most of the static grasp postures).

Two models, both fitted to joint-angle samples (N, 20) in radians,
:data:`models.hand.spec.JOINT_NAMES` order (the training grasps come from the testbed's
``check-grasps --joints``; the harness reads them, :mod:`sim.harness.synergies`):

- :class:`PCASynergies`: the mean and the principal directions, ``q = mean + z @ basis[:K]``
  (linear; ``K`` chosen at use, since the components are nested);
- :class:`LocalPCASynergies`, the non-linear alternative: the samples split into ``clusters``
  by k-means (k-means++ seeding, seeded), a PCA of each cluster, and a posture encoded by the
  cluster whose K-component reconstruction is closest (a piecewise-linear manifold: the
  grasps' postures lie on a curved set, an open hand and the three closed pre-shapes, which
  one plane fits worse than a few local ones). It costs one cluster index more per posture.

Both save to and load from ``.npz`` (``kind``, ``mean``, ``basis``, ``std``, and the local
model's per-cluster arrays). The particle filter in the reduced space is ``pf-hand`` with
``synergies=PATH``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _pca(X: np.ndarray):
    """(mean (20,), basis (20, 20) rows = directions by decreasing variance, std (20,))."""
    mean = X.mean(0)
    _, s, Vt = np.linalg.svd(X - mean, full_matrices=False)
    std = s / np.sqrt(max(len(X) - 1, 1))
    basis = np.zeros((X.shape[1], X.shape[1]))
    basis[:len(Vt)] = Vt
    sd = np.zeros(X.shape[1])
    sd[:len(std)] = std
    return mean, basis, sd


@dataclass
class PCASynergies:
    """Principal components of joint angles: ``mean`` (20,), ``basis`` (20, 20) (row k: the
    k-th direction), ``std`` (20,) the samples' spread along each."""

    mean: np.ndarray
    basis: np.ndarray
    std: np.ndarray

    @classmethod
    def fit(cls, joints_rad) -> PCASynergies:
        X = np.asarray(joints_rad, float).reshape(-1, 20)
        if len(X) < 2:
            raise ValueError(f"synergies need at least 2 postures, got {len(X)}")
        return cls(*_pca(X))

    def encode(self, joints_rad, k: int) -> np.ndarray:
        return (np.asarray(joints_rad, float) - self.mean) @ self.basis[:k].T

    def decode(self, z) -> np.ndarray:
        z = np.asarray(z, float)
        return self.mean + z @ self.basis[:z.shape[-1]]

    def reconstruct(self, joints_rad, k: int) -> np.ndarray:
        return self.decode(self.encode(joints_rad, k))

    def explained(self) -> np.ndarray:
        """(20,) the cumulative share of the training variance the first 1..20 components hold."""
        v = self.std ** 2
        return np.cumsum(v) / v.sum()

    def save(self, path):
        np.savez(path, kind="pca", mean=self.mean, basis=self.basis, std=self.std)


@dataclass
class LocalPCASynergies:
    """k-means clusters of postures, each with its own PCA (module docstring)."""

    centres: np.ndarray  # (C, 20)
    means: np.ndarray  # (C, 20)
    bases: np.ndarray  # (C, 20, 20)
    stds: np.ndarray  # (C, 20)

    @classmethod
    def fit(cls, joints_rad, clusters: int = 4, *, seed: int = 0, iterations: int = 50) -> LocalPCASynergies:
        X = np.asarray(joints_rad, float).reshape(-1, 20)
        if len(X) < 2 * clusters:
            raise ValueError(f"{clusters} clusters need at least {2 * clusters} postures, got {len(X)}")
        rng = np.random.default_rng(seed)
        centres = [X[rng.integers(len(X))]]
        for _ in range(1, clusters):  # k-means++ seeding
            d2 = np.min([((X - c) ** 2).sum(1) for c in centres], axis=0)
            centres.append(X[rng.choice(len(X), p=d2 / d2.sum())])
        C = np.array(centres)
        for _ in range(iterations):
            label = np.argmin(((X[:, None] - C[None]) ** 2).sum(-1), axis=1)
            new = np.array([X[label == c].mean(0) if (label == c).any() else C[c] for c in range(clusters)])
            if np.allclose(new, C):
                break
            C = new
        label = np.argmin(((X[:, None] - C[None]) ** 2).sum(-1), axis=1)
        parts = [_pca(X[label == c]) if (label == c).sum() >= 2 else (C[c], np.eye(20), np.zeros(20))
                 for c in range(clusters)]
        return cls(C, np.array([p[0] for p in parts]), np.array([p[1] for p in parts]), np.array([p[2] for p in parts]))

    def reconstruct(self, joints_rad, k: int) -> np.ndarray:
        """Each posture through the cluster whose k-component reconstruction is closest."""
        q = np.asarray(joints_rad, float).reshape(-1, 20)
        best = np.full(q.shape, np.nan)
        err = np.full(len(q), np.inf)
        for m, B in zip(self.means, self.bases):
            r = m + ((q - m) @ B[:k].T) @ B[:k]
            e = ((r - q) ** 2).sum(1)
            better = e < err
            best[better], err[better] = r[better], e[better]
        return best.reshape(np.shape(joints_rad))

    def save(self, path):
        np.savez(path, kind="local-pca", centres=self.centres, means=self.means, bases=self.bases, stds=self.stds)


def load_synergies(path) -> PCASynergies | LocalPCASynergies:
    """A model saved by :meth:`PCASynergies.save` or :meth:`LocalPCASynergies.save`; a
    ValueError naming the file when it is neither."""
    try:
        with np.load(path) as z:
            kind = str(z["kind"])
            if kind == "pca":
                return PCASynergies(z["mean"], z["basis"], z["std"])
            if kind == "local-pca":
                return LocalPCASynergies(z["centres"], z["means"], z["bases"], z["stds"])
    except (OSError, KeyError, ValueError) as e:
        raise ValueError(f"{path}: not a synergies file ({e})") from None
    raise ValueError(f"{path}: unknown synergies kind {kind!r}")


def reconstruction_error_deg(model, joints_rad, k: int) -> float:
    """RMS over the postures and the 20 angles of the k-component reconstruction error (deg)."""
    q = np.asarray(joints_rad, float).reshape(-1, 20)
    return float(np.degrees(np.sqrt(np.mean((model.reconstruct(q, k) - q) ** 2))))
