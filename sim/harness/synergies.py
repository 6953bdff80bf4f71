"""Learning and measuring finger synergies from the testbed's grasps: ``grasp-testbed synergies``.

The training data are the joint-angle files of ``check-grasps --joints DIR`` (one ``NAME.npz``
per trial: ``joints_rad`` (frames, 20), ``participant``, ``case``, ``grasp_type``, ``trial``;
FORMAT.md). Every camera frame of a trial is a posture (the reach's open hand, the closing, the
hold), and the split is by participant: the models are fitted to some participants' trials and
measured on the others' (a synergy must hold for a hand it has not seen).

- ``learn``: fit :class:`trackers.hand.synergies.PCASynergies` (or the local-PCA alternative)
  and save it, for ``pf-hand --param synergies=PATH``;
- ``evaluate``: the reconstruction error (RMS degrees over the test postures' 20 angles)
  against the number of components, for PCA and for the local PCA, written as
  ``synergies.json`` and ``synergies.png``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..dataset import DatasetError


def load_joints(joints_dir, participants=None) -> tuple[np.ndarray, dict]:
    """All postures (N, 20) of the trials in ``joints_dir`` of the given participants (all when
    None), and per participant the trial count."""
    folder = Path(joints_dir)
    files = sorted(folder.glob("*.npz")) if folder.is_dir() else []
    if not files:
        raise DatasetError(f"{joints_dir}: no joint-angle files (NAME.npz from check-grasps --joints)")
    out, count = [], {}
    for f in files:
        try:
            with np.load(f) as z:
                k, q = int(z["participant"]), np.asarray(z["joints_rad"], float)
        except (OSError, KeyError, ValueError) as e:
            raise DatasetError(f"{f}: not a joint-angle file of check-grasps ({e})") from None
        if q.ndim != 2 or q.shape[1] != 20:
            raise DatasetError(f"{f}: joints_rad has shape {q.shape}, not (frames, 20)")
        if participants is None or k in participants:
            out.append(q)
            count[k] = count.get(k, 0) + 1
    if not out:
        raise DatasetError(f"{joints_dir}: no trial of participants {sorted(participants)}")
    return np.concatenate(out), count


def learn(joints_dir, out_path, *, participants=None, kind: str = "pca", clusters: int = 4, seed: int = 0) -> Path:
    from trackers.hand.synergies import LocalPCASynergies, PCASynergies

    X, _ = load_joints(joints_dir, participants)
    if kind == "pca":
        model = PCASynergies.fit(X)
    elif kind == "local-pca":
        model = LocalPCASynergies.fit(X, clusters, seed=seed)
    else:
        raise ValueError(f"unknown synergies kind {kind!r} (pca or local-pca)")
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    model.save(out)
    return out


def evaluate(joints_dir, out_dir, *, train, test, max_components: int = 10, clusters: int = 4, seed: int = 0) -> dict:
    """Fit both models on the ``train`` participants, measure on the ``test`` ones (module
    docstring); returns and writes the curve."""
    from trackers.hand.synergies import LocalPCASynergies, PCASynergies, reconstruction_error_deg

    if set(train) & set(test):
        raise ValueError(f"train and test participants overlap: {sorted(set(train) & set(test))}")
    Xtr, ntr = load_joints(joints_dir, set(train))
    Xte, nte = load_joints(joints_dir, set(test))
    pca = PCASynergies.fit(Xtr)
    local = LocalPCASynergies.fit(Xtr, clusters, seed=seed)
    ks = list(range(0, max_components + 1))
    doc = {"joints_dir": str(Path(joints_dir).resolve()), "train_participants": sorted(train),
           "test_participants": sorted(test), "train_trials": ntr, "test_trials": nte,
           "train_postures": len(Xtr), "test_postures": len(Xte), "clusters": clusters,
           "components": ks,
           "pca_error_deg": [reconstruction_error_deg(pca, Xte, k) for k in ks],
           "local_pca_error_deg": [reconstruction_error_deg(local, Xte, k) for k in ks],
           "pca_train_error_deg": [reconstruction_error_deg(pca, Xtr, k) for k in ks],
           "pca_explained": [0.0] + pca.explained()[:max_components].tolist()}
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "synergies.json").write_text(json.dumps(doc, indent=1))
    _plot(doc, out / "synergies.png")
    return doc


def _plot(doc, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    ks = doc["components"]
    ax.plot(ks, doc["pca_error_deg"], "o-", label=f"PCA, test participants {doc['test_participants']}")
    ax.plot(ks, doc["local_pca_error_deg"], "s-", label=f"local PCA ({doc['clusters']} clusters), test")
    ax.plot(ks, doc["pca_train_error_deg"], ":", color="grey", label="PCA, training participants")
    ax.set_xlabel("synergies (components)")
    ax.set_ylabel("reconstruction error, RMS over 20 angles (deg)")
    ax.set_title("Finger synergies of the testbed's grasps")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
