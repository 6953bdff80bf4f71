"""A conditional Restricted Boltzmann Machine for motion (GRASP D3 report section 3.2, after
Taylor, Hinton and Roweis 2006), NumPy only.

Units: real-valued Gaussian visible units of unit variance (the data are normalised to zero
mean and unit variance per dimension before training) and binary hidden units. The past
``order`` visible frames, concatenated newest first into ``u`` (``order * n_visible``), enter as
directed, dynamic biases (the report's Fig. 3.14):

- visible biases ``b_v + u A`` (``A``: the autoregressive visible-to-visible links),
- hidden biases ``b_h + u B`` (``B``: the past-to-hidden links).

Energy, given the past: ``E(v, h | u) = |v - bv*|^2 / 2 - h . bh* - v W h`` with ``bv*``, ``bh*``
the dynamic biases; so ``p(h_j = 1 | v, u) = sigmoid(bh*_j + (v W)_j)`` and ``p(v | h, u) =
N(bv* + W h, I)`` (the report's two phases), and the free energy is
``F(v | u) = |v - bv*|^2 / 2 - sum_j softplus(bh*_j + (v W)_j)``.

Training (:meth:`CRBM.train`): contrastive divergence CD-k on mini-batches of frames with
their pasts, the reconstruction of the visible units their mean (as Taylor et al.), the updates
of the report's section 3.2.2 (``dW ~ <v h>_data - <v h>_recon``, ``dB ~ u (<h>_data -
<h>_recon)``, ``dA ~ u (v - <v>_recon)``), with momentum and weight decay (on W, A and B) as
options. Generation (:meth:`CRBM.generate`): from a start of ``order`` frames, each new frame
begins at the last one plus a little Gaussian noise and runs ``gibbs`` alternating iterations
(hidden units sampled, the last time their probabilities; visible units their mean; 30 in the
report), then is appended to the past. Every random draw comes
from the ``rng`` given, so a seed fixes the result. Saved and loaded as one ``.npz``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import zipfile
from pathlib import Path

import numpy as np

FORMAT = "grasp-testbed crbm 1"


def _sigmoid(x):
    return 0.5 * (1.0 + np.tanh(0.5 * x))  # overflow-free logistic


def _softplus(x):
    return np.logaddexp(0.0, x)


@dataclass
class CRBM:
    """A Gaussian-binary conditional RBM (module docstring)."""

    n_visible: int
    n_hidden: int
    order: int
    W: np.ndarray = field(repr=False, default=None)
    b_v: np.ndarray = field(repr=False, default=None)
    b_h: np.ndarray = field(repr=False, default=None)
    A: np.ndarray = field(repr=False, default=None)
    B: np.ndarray = field(repr=False, default=None)

    @classmethod
    def new(cls, n_visible: int, n_hidden: int, order: int, rng, scale: float = 0.01) -> "CRBM":
        """Small random weights (``scale`` standard deviation), zero biases."""
        for name, v, lo in (("n_visible", n_visible, 1), ("n_hidden", n_hidden, 1), ("order", order, 1)):
            if int(v) != v or v < lo:
                raise ValueError(f"crbm: {name}: expected an integer >= {lo}, got {v!r}")
        nu = order * n_visible
        return cls(int(n_visible), int(n_hidden), int(order), rng.normal(0, scale, (n_visible, n_hidden)),
                   np.zeros(n_visible), np.zeros(n_hidden), rng.normal(0, scale, (nu, n_visible)),
                   rng.normal(0, scale, (nu, n_hidden)))

    # -- the conditional distributions ------------------------------------------------------
    def dynamic_biases(self, u):
        """(bv*, bh*) for pasts ``u`` (..., order * n_visible)."""
        u = np.asarray(u, float)
        return self.b_v + u @ self.A, self.b_h + u @ self.B

    def hidden_probs(self, v, u):
        """p(h = 1 | v, u), (..., n_hidden)."""
        _, bh = self.dynamic_biases(u)
        return _sigmoid(bh + np.asarray(v, float) @ self.W)

    def visible_mean(self, h, u):
        """E[v | h, u], (..., n_visible)."""
        bv, _ = self.dynamic_biases(u)
        return bv + np.asarray(h, float) @ self.W.T

    def free_energy(self, v, u):
        """F(v | u) (...,): ``-log sum_h exp(-E(v, h | u))``."""
        v = np.asarray(v, float)
        bv, bh = self.dynamic_biases(u)
        return 0.5 * ((v - bv) ** 2).sum(-1) - _softplus(bh + v @ self.W).sum(-1)

    # -- data ------------------------------------------------------------------------------
    def cases(self, sequences):
        """(v (M, n_visible), u (M, order * n_visible)): every frame of every sequence that has
        ``order`` frames before it, with its past (newest first)."""
        vs, us = [], []
        for k, s in enumerate(sequences):
            s = np.asarray(s, float)
            if s.ndim != 2 or s.shape[1] != self.n_visible:
                raise ValueError(f"crbm: sequence {k}: expected (frames, {self.n_visible}), got {s.shape}")
            if len(s) <= self.order:
                raise ValueError(f"crbm: sequence {k}: {len(s)} frames, the model needs more than its order "
                                 f"{self.order}")
            for t in range(self.order, len(s)):
                vs.append(s[t])
                us.append(s[t - self.order:t][::-1].ravel())
        return np.array(vs), np.array(us)

    # -- learning --------------------------------------------------------------------------
    def reconstruction_error(self, v, u) -> float:
        """Mean squared error of the one-step mean-field reconstruction of ``v``."""
        return float(((self.visible_mean(self.hidden_probs(v, u), u) - v) ** 2).mean())

    def train(self, sequences, *, epochs: int = 200, rate: float = 1e-3, k: int = 1, batch: int = 100,
              momentum: float = 0.0, weight_decay: float = 0.0, rng, progress=None) -> list[float]:
        """CD-k training on ``sequences`` (module docstring); returns the reconstruction error
        after each epoch. ``progress(epoch, error)`` after each epoch."""
        v_all, u_all = self.cases(sequences)
        if not rate > 0 or k < 1 or batch < 1 or not 0 <= momentum < 1 or weight_decay < 0:
            raise ValueError("crbm: train: expected rate > 0, k >= 1, batch >= 1, 0 <= momentum < 1, "
                             "weight_decay >= 0")
        names = ("W", "b_v", "b_h", "A", "B")
        vel = {n: np.zeros_like(getattr(self, n)) for n in names}
        scale = max(float((v_all ** 2).mean()), 1e-12)  # the data's mean square: a diverged model is far above it
        errors = []
        for epoch in range(epochs):
            order = rng.permutation(len(v_all))
            for start in range(0, len(order), batch):
                idx = order[start:start + batch]
                v0, u = v_all[idx], u_all[idx]
                bv, bh = self.dynamic_biases(u)
                h0 = _sigmoid(bh + v0 @ self.W)
                vk, hk = v0, h0
                for _ in range(k):
                    hs = (rng.random(hk.shape) < hk).astype(float)
                    vk = bv + hs @ self.W.T
                    hk = _sigmoid(bh + vk @ self.W)
                m = len(idx)
                grads = {"W": (v0.T @ h0 - vk.T @ hk) / m, "b_v": (v0 - vk).mean(0), "b_h": (h0 - hk).mean(0),
                         "A": u.T @ (v0 - vk) / m, "B": u.T @ (h0 - hk) / m}
                for n in names:
                    g = grads[n] - (weight_decay * getattr(self, n) if n in ("W", "A", "B") else 0.0)
                    vel[n] = momentum * vel[n] + rate * g
                    setattr(self, n, getattr(self, n) + vel[n])
            err = self.reconstruction_error(v_all, u_all)
            if not err <= 100 * scale:  # 100 x worse than reconstructing zeros, or not a number
                raise ArithmeticError(f"crbm: training diverged at epoch {epoch + 1} (learning rate {rate:g} too "
                                      "high for data that are not normalised?)")
            errors.append(err)
            if progress:
                progress(epoch + 1, err)
        return errors

    # -- generation ------------------------------------------------------------------------
    def generate(self, start, frames: int, *, gibbs: int = 30, noise: float = 0.01, rng) -> np.ndarray:
        """``frames`` new frames after ``start`` (at least ``order`` frames, (T, n_visible), or a
        batch (B, T, n_visible) generated side by side; its last ``order`` frames are the past):
        (frames, n_visible) or (B, frames, n_visible). Each frame starts from the previous one
        plus Gaussian noise of sd ``noise`` (the report: "adding Gaussian noise"; 0.01 as Taylor
        et al.'s code), then runs ``gibbs`` alternating iterations, the hidden units sampled
        except in the last, which uses their probabilities (mean field, as Taylor et al.'s
        code: measured on the grasp actions, it halves the jitter a sampled last step leaves,
        59 against 90 mm mean error from the first frames)."""
        start = np.asarray(start, float)
        single = start.ndim == 2
        s = start[None] if single else start
        if s.ndim != 3 or s.shape[2] != self.n_visible or s.shape[1] < self.order:
            raise ValueError(f"crbm: generate: the start must be (>= {self.order}, {self.n_visible}) frames "
                             f"(or a batch of them), got {start.shape}")
        if int(frames) != frames or frames < 0 or int(gibbs) != gibbs or gibbs < 1 or not noise >= 0:
            raise ValueError(f"crbm: generate: expected frames >= 0, gibbs >= 1 and noise >= 0, got {frames}, "
                             f"{gibbs}, {noise}")
        hist = [s[:, -1 - q] for q in range(self.order)]  # newest first
        out = np.empty((len(s), int(frames), self.n_visible))
        for t in range(int(frames)):
            bv, bh = self.dynamic_biases(np.concatenate(hist, axis=1))
            v = hist[0] + noise * rng.standard_normal(hist[0].shape)
            for it in range(int(gibbs)):
                p = _sigmoid(bh + v @ self.W)
                h = p if it == gibbs - 1 else (rng.random(p.shape) < p).astype(float)
                v = bv + h @ self.W.T
            out[:, t] = v
            hist = [v] + hist[:-1]
        return out[0] if single else out

    def hidden_activations(self, sequence) -> np.ndarray:
        """p(h = 1 | v_t, past) for every frame t >= ``order`` of ``sequence`` (T, n_visible):
        (T - order, n_hidden), the features of the report's classifier (section 3.2.4)."""
        v, u = self.cases([sequence])
        return self.hidden_probs(v, u)

    # -- files -----------------------------------------------------------------------------
    def save(self, path, **extra) -> Path:
        """Write the model (and ``extra`` arrays, e.g. the data's normalisation) to ``path``."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez(tmp, format=np.array(FORMAT), n_visible=self.n_visible, n_hidden=self.n_hidden, order=self.order,
                 W=self.W, b_v=self.b_v, b_h=self.b_h, A=self.A, B=self.B,
                 **{f"extra_{k}": np.asarray(v) for k, v in extra.items()})
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path) -> tuple["CRBM", dict]:
        """(model, extra arrays) from :meth:`save`'s file; ValueError naming the file otherwise."""
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"{path}: no such model file")
        try:
            with np.load(path, allow_pickle=False) as z:
                if "format" not in z or str(z["format"]) != FORMAT:
                    raise LookupError
                m = cls(int(z["n_visible"]), int(z["n_hidden"]), int(z["order"]), z["W"].copy(), z["b_v"].copy(),
                        z["b_h"].copy(), z["A"].copy(), z["B"].copy())
                extra = {k[6:]: z[k].copy() for k in z.files if k.startswith("extra_")}
        except LookupError:
            raise ValueError(f"{path}: not a cRBM model (a {FORMAT!r} file)") from None
        except (OSError, EOFError, ValueError, zipfile.BadZipFile) as e:
            raise ValueError(f"{path}: unreadable cRBM model ({e})") from None
        nu = m.order * m.n_visible
        shapes = {"W": (m.n_visible, m.n_hidden), "b_v": (m.n_visible,), "b_h": (m.n_hidden,),
                  "A": (nu, m.n_visible), "B": (nu, m.n_hidden)}
        for n, shp in shapes.items():
            if getattr(m, n).shape != shp:
                raise ValueError(f"{path}: {n}: shape {getattr(m, n).shape}, expected {shp}")
        return m, extra
