"""Small classifiers for grasp actions (GRASP D3 report section 3.2.4), NumPy only.

:class:`FeedForward` is the report's network: the inputs (per frame: the cRBM's hidden-unit
activation probabilities, or raw frames for a baseline) standardised, one layer of ``hidden``
tanh units (the report: 3) and either

- ``output="linear"``: the report's single linear real-valued unit trained (squared error) to
  output the class number 1..K; an action's class is the mean output over its frames, rounded
  to the nearest class number (clipped to 1..K);
- ``output="softmax"``: K outputs with a softmax, trained by cross-entropy; an action's class
  is the one with the highest mean log-probability over its frames.

``hidden=0`` gives a linear model (with ``output="softmax"``: multinomial logistic regression,
the plain classifier of the raw-trajectory baseline). Training (the report used MATLAB's default
back-propagation, Levenberg-Marquardt; here: full-batch Adam, step ``rate`` 0.01, ``epochs``
(500) iterations, L2 penalty ``weight_decay`` on the weights), every random draw (the initial
weights, Glorot-uniform) from the ``rng`` given.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _log_softmax(z):
    z = z - z.max(-1, keepdims=True)
    return z - np.log(np.exp(z).sum(-1, keepdims=True))


@dataclass
class FeedForward:
    """A one-hidden-layer network (module docstring)."""

    classes: int
    hidden: int = 3
    output: str = "linear"
    params: dict = field(default_factory=dict, repr=False)
    mean: np.ndarray = field(default=None, repr=False)
    std: np.ndarray = field(default=None, repr=False)

    def __post_init__(self):
        if self.output not in ("linear", "softmax"):
            raise ValueError(f"feed-forward: output: expected 'linear' or 'softmax', got {self.output!r}")
        if int(self.classes) != self.classes or self.classes < 2 or int(self.hidden) != self.hidden or self.hidden < 0:
            raise ValueError(f"feed-forward: expected classes >= 2 and hidden >= 0, got {self.classes}, {self.hidden}")

    # -- the network -----------------------------------------------------------------------
    def _forward(self, x, p):
        h = np.tanh(x @ p["W1"] + p["b1"]) if self.hidden else x
        return h, h @ p["W2"] + p["b2"]

    def _loss_grads(self, x, y, p, weight_decay):
        h, z = self._forward(x, p)
        n = len(x)
        if self.output == "linear":
            r = z[:, 0] - (y + 1.0)  # class numbers 1..K
            loss = 0.5 * float((r ** 2).mean())
            dz = r[:, None] / n
        else:
            ls = _log_softmax(z)
            loss = -float(ls[np.arange(n), y].mean())
            dz = np.exp(ls)
            dz[np.arange(n), y] -= 1.0
            dz /= n
        g = {"W2": h.T @ dz, "b2": dz.sum(0)}
        if self.hidden:
            dh = (dz @ p["W2"].T) * (1.0 - h ** 2)
            g["W1"], g["b1"] = x.T @ dh, dh.sum(0)
        for k in ("W1", "W2"):
            if k in g:
                loss += 0.5 * weight_decay * float((p[k] ** 2).sum())
                g[k] = g[k] + weight_decay * p[k]
        return loss, g

    def fit(self, x, y, *, rng, epochs: int = 500, rate: float = 0.01, weight_decay: float = 1e-4) -> list[float]:
        """Train on inputs ``x`` (N, D) with labels ``y`` (N,) in 0..K-1; returns the loss per
        iteration."""
        x = np.asarray(x, float)
        y = np.asarray(y, int)
        if x.ndim != 2 or y.shape != (len(x),):
            raise ValueError(f"feed-forward: fit: expected x (N, D) and y (N,), got {x.shape}, {y.shape}")
        if len(x) == 0 or y.min() < 0 or y.max() >= self.classes:
            raise ValueError(f"feed-forward: fit: labels must lie in 0..{self.classes - 1}")
        self.mean, self.std = x.mean(0), x.std(0)
        self.std = np.where(self.std > 1e-12, self.std, 1.0)
        xs = (x - self.mean) / self.std
        d = x.shape[1]
        n_out = 1 if self.output == "linear" else self.classes
        glorot = lambda a, b: rng.uniform(-1, 1, (a, b)) * np.sqrt(6.0 / (a + b))  # noqa: E731
        p = {}
        if self.hidden:
            p["W1"], p["b1"] = glorot(d, self.hidden), np.zeros(self.hidden)
        p["W2"], p["b2"] = glorot(self.hidden or d, n_out), np.zeros(n_out)
        if self.output == "linear":
            p["b2"][:] = y.mean() + 1.0
        m1 = {k: np.zeros_like(v) for k, v in p.items()}
        m2 = {k: np.zeros_like(v) for k, v in p.items()}
        losses = []
        for it in range(1, epochs + 1):  # Adam (beta 0.9, 0.999)
            loss, g = self._loss_grads(xs, y, p, weight_decay)
            if not np.isfinite(loss):
                raise ArithmeticError(f"feed-forward: training diverged at iteration {it}")
            losses.append(loss)
            for k in p:
                m1[k] = 0.9 * m1[k] + 0.1 * g[k]
                m2[k] = 0.999 * m2[k] + 0.001 * g[k] ** 2
                p[k] = p[k] - rate * (m1[k] / (1 - 0.9 ** it)) / (np.sqrt(m2[k] / (1 - 0.999 ** it)) + 1e-8)
        self.params = p
        return losses

    # -- prediction ------------------------------------------------------------------------
    def frame_output(self, x) -> np.ndarray:
        """Per input row: the linear output (N,) (class numbers 1..K) or the class
        log-probabilities (N, K)."""
        if not self.params:
            raise ValueError("feed-forward: not trained")
        _, z = self._forward((np.asarray(x, float) - self.mean) / self.std, self.params)
        return z[:, 0] if self.output == "linear" else _log_softmax(z)

    def predict_action(self, x) -> int:
        """The class (0..K-1) of one action given its frames' inputs ``x`` (frames, D)."""
        z = self.frame_output(x)
        if self.output == "linear":
            return int(np.clip(np.rint(z.mean()), 1, self.classes)) - 1
        return int(np.argmax(z.mean(0)))


def confusion(truth, predicted, classes: int) -> np.ndarray:
    """(classes, classes) counts, row = true class, column = predicted."""
    m = np.zeros((classes, classes), int)
    for t, p in zip(truth, predicted):
        m[int(t), int(p)] += 1
    return m
