"""Conditional RBMs on the testbed's grasp trajectories (GRASP D3 report section 3.2):
``grasp-testbed crbm train | generate | classify``.

The data are the tracker-sensor streams of grasp trials: a folder of ``check-grasps --sensors``
files (one ``NAME.npz`` per trial, no images) or a set folder of rendered sequences
(``generate-set``; each ``groundtruth.npz`` holds the same stream). Each trial becomes one action
(:mod:`trackers.motion_models.trajectories`: thumb, index and middle tips plus the palm, 12-D,
100 frames, the measured stream, i.e. with the tracker's noise), labelled with its grasp type and
its object. The split is by participant: the model and the classifiers are trained on some
participants' actions and measured on the others'.

- ``train``: fit the normalisation and the cRBM (:class:`trackers.motion_models.crbm.CRBM`)
  on the training participants; the file keeps the normalisation, the participants, the
  reconstruction error per epoch and the time per epoch.
- ``generate``: for each action and each start offset k, start the model with frames k..k+2
  (the real ones) and generate the rest of the action; the error is the mean distance (mm) over
  the four sensors and the generated frames (and at the action's last frame), beside two
  baselines that need no model: the start's last frame held still, and the training
  participants' mean action (time-normalised, so it knows when the action began). Writes ``generate.json``, ``generated.npz`` and
  the plots ``trajectories.png`` (Figs. 3.15/3.16: real against generated), ``offsets.png``
  (Fig. 3.17: started at several offsets) and ``offset_error.png`` (the error curve).
- ``classify``: per frame, the hidden units' activation probabilities of the model into the
  report's feed-forward network (3 tanh units, one linear output trained to the class number),
  trained on the model's training participants and tested on the others; beside it in the same
  run, the same network with a softmax output, and two baselines without the cRBM: the same
  network on the raw 12-D frames and a multinomial logistic regression on the whole raw
  trajectory (100 x 12). Targets: grasp type and object; the class numbers of the linear
  output are the classes in alphabetical order (grasp types: 1 cylindrical, 2 pinch, 3
  spherical). Each is also measured on the first 10 %, 20 %, ... of the action (how early
  an action is recognised). Writes ``classify.json`` (accuracies,
  confusion matrices, per-action predictions) and the plots ``activations.png`` (Fig. 3.18:
  hidden activations and class output over an action of each class), ``classes.png``
  (Fig. 3.19: the class output of every held-out action, the confusion matrices) and
  ``early.png`` (accuracy against the share of the action seen).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from ..dataset import DatasetError

TARGETS = ("grasp_type", "object")


# -- data ---------------------------------------------------------------------------------------
def _sensor_file(f: Path) -> dict:
    try:
        with np.load(f) as z:
            return {"names": [str(n) for n in z["sensor_names"]], "time_s": np.asarray(z["sensor_time_s"], float),
                    "true": np.asarray(z["sensor_pos_m"], float), "measured": np.asarray(z["sensor_measured_pos_m"], float),
                    "participant": int(z["participant"]), "case": str(z["case"]), "grasp_type": str(z["grasp_type"]),
                    "object": str(z["object"]), "trial": int(z["trial"]), "success": bool(z["success"])}
    except (OSError, KeyError, ValueError, EOFError) as e:
        raise DatasetError(f"{f}: not a sensor-stream file of check-grasps --sensors ({e})") from None


def _sequence(seq: Path) -> dict | None:
    meta = json.loads((seq / "meta.json").read_text())
    g = meta.get("scene_extras", {}).get("grasp")
    if not g:
        return None
    kinds = {o.get("name"): o.get("type") for o in meta.get("scenario", {}).get("objects") or []}
    try:
        with np.load(seq / "groundtruth.npz", allow_pickle=False) as z:
            rec = {"names": [str(n) for n in z["sensor_names"]], "time_s": np.asarray(z["sensor_time_s"], float),
                   "true": np.asarray(z["sensor_pos_m"], float),
                   "measured": np.asarray(z["sensor_measured_pos_m"], float)}
    except (OSError, KeyError, ValueError, EOFError) as e:
        raise DatasetError(f"{seq / 'groundtruth.npz'}: no tracker-sensor stream ({e})") from None
    obj = kinds.get(g["object"], g["object"])
    return rec | {"participant": int(g["participant"]), "case": f"{obj}_{g['grasp']}", "grasp_type": g["grasp"],
                  "object": obj, "trial": int(g["trial"]), "success": bool(g["success"])}


def load_actions(folder, participants=None, *, measured: bool = True) -> list[dict]:
    """Every grasp trial in ``folder`` (sensor files or a set folder; module docstring) of the
    given participants (all when None) as an action: the record's labels plus ``name``,
    ``frames`` (100, 12, metres) and ``window_s`` (start, end)."""
    from trackers.motion_models.trajectories import ACTION_SENSORS, action_frames

    root = Path(folder)
    if not root.is_dir():
        raise DatasetError(f"{folder}: no such folder (sensor files of check-grasps --sensors, or a set folder)")
    recs = []
    for f in sorted(root.glob("*.npz")):
        recs.append((f.stem, f, _sensor_file(f)))
    for seq in sorted(p for p in root.iterdir() if p.is_dir()):
        if (seq / "meta.json").is_file() and (seq / "groundtruth.npz").is_file():
            r = _sequence(seq)
            if r is not None:
                recs.append((seq.name, seq / "groundtruth.npz", r))
    if not recs:
        raise DatasetError(f"{folder}: no grasp trials (NAME.npz of check-grasps --sensors, or sequence folders "
                           "of a grasp set)")
    out = []
    for name, src, r in recs:
        if participants is not None and r["participant"] not in participants:
            continue
        missing = [s for s in ACTION_SENSORS if s not in r["names"]]
        if missing:
            raise DatasetError(f"{src}: sensor_names lacks {', '.join(missing)}")
        idx = [r["names"].index(s) for s in ACTION_SENSORS]
        stream = r["measured" if measured else "true"][:, idx]
        try:
            frames, window = action_frames(r["time_s"], stream)
        except ValueError as e:
            raise DatasetError(f"{src}: {e}") from None
        out.append({k: r[k] for k in ("participant", "case", "grasp_type", "object", "trial", "success")}
                   | {"name": name, "frames": frames, "window_s": window})
    if not out:
        raise DatasetError(f"{folder}: no grasp trial of participants {sorted(participants)}")
    return out


def _participants(model_extra) -> list[int]:
    return [int(p) for p in np.atleast_1d(model_extra["participants"])]


# -- train ------------------------------------------------------------------------------------------
def train(folder, out_path, *, participants=None, hidden: int = 150, order: int = 3, epochs: int = 200,
          rate: float = 1e-3, k: int = 1, batch: int = 100, momentum: float = 0.9, weight_decay: float = 2e-4,
          seed: int = 0, log=None) -> dict:
    """Fit the normalisation and a cRBM to the actions of ``participants`` (all when None) and
    save it to ``out_path``. Defaults: the report's 150 hidden units, order 3, 200 epochs at
    learning rate 1e-3, CD-1; momentum 0.9, weight decay 2e-4 and mini-batches of 100 frames as
    Taylor et al.'s code (the report does not state them). Returns a summary."""
    from trackers.motion_models.crbm import CRBM
    from trackers.motion_models.trajectories import ACTION_SENSORS, Normaliser

    acts = load_actions(folder, participants)
    norm = Normaliser.fit([a["frames"] for a in acts])
    rng = np.random.default_rng(seed)
    model = CRBM.new(acts[0]["frames"].shape[1], hidden, order, rng)
    every = max(1, epochs // 10)
    t0 = time.perf_counter()

    def progress(e, err):
        if log and (e % every == 0 or e == epochs):
            log(f"crbm train: epoch {e}/{epochs}, reconstruction error {err:.4f} ({time.perf_counter() - t0:.1f} s)")

    errors = model.train([norm.apply(a["frames"]) for a in acts], epochs=epochs, rate=rate, k=k, batch=batch,
                         momentum=momentum, weight_decay=weight_decay, rng=rng, progress=progress)
    wall = time.perf_counter() - t0
    parts = sorted({a["participant"] for a in acts})
    model.save(out_path, mean=norm.mean, std=norm.std, participants=np.array(parts), sensors=np.array(ACTION_SENSORS),
               mean_action=np.mean([a["frames"] for a in acts], axis=0),
               errors=np.array(errors), epoch_s=wall / max(epochs, 1), actions=len(acts),
               settings=json.dumps({"epochs": epochs, "rate": rate, "k": k, "batch": batch, "momentum": momentum,
                                    "weight_decay": weight_decay, "seed": seed}))
    return {"model": str(out_path), "participants": parts, "actions": len(acts), "epochs": epochs,
            "epoch_s": wall / max(epochs, 1), "train_s": wall, "error_first": errors[0] if errors else None,
            "error_last": errors[-1] if errors else None}


def _load_model(path):
    from trackers.motion_models.crbm import CRBM
    from trackers.motion_models.trajectories import Normaliser

    model, extra = CRBM.load(path)
    for key in ("mean", "std", "participants"):
        if key not in extra:
            raise DatasetError(f"{path}: lacks extra_{key} (not a model of grasp-testbed crbm train)")
    return model, Normaliser(extra["mean"], extra["std"]), extra


# -- generate ------------------------------------------------------------------------------------------
def generate(model_path, folder, out_dir, *, participants=None, offsets=(0, 10, 20, 30, 40, 50, 60),
             gibbs: int = 30, noise: float = 0.01, seed: int = 0, log=None) -> dict:
    """Generation from real starts at each offset (module docstring). ``participants``: the
    actions to start from (default: all in ``folder``); each action is marked as of a training
    participant of the model or not."""
    model, norm, extra = _load_model(model_path)
    acts = load_actions(folder, participants)
    train_parts = set(_participants(extra))
    n = acts[0]["frames"].shape[0]
    offsets = sorted(set(int(k) for k in offsets))
    if not offsets or offsets[0] < 0 or offsets[-1] + model.order >= n:
        raise ValueError(f"crbm generate: offsets must lie in 0..{n - model.order - 1}, got {offsets}")
    rng = np.random.default_rng(seed)
    real = np.stack([a["frames"] for a in acts])  # (A, n, 12) metres
    z = norm.apply(real)
    gen = np.full((len(offsets),) + real.shape, np.nan)
    err = np.full((len(offsets), len(acts)), np.nan)
    end = np.full_like(err, np.nan)
    frames_made, t_gen = 0, 0.0

    def distance(a, b):  # mean over sensors of the 3D distance, (actions, frames) in mm
        return 1000 * np.linalg.norm((a - b).reshape(len(acts), -1, 4, 3), axis=3).mean(axis=2)

    base = {"still_mm": [], "mean_action_mm": []}
    mean_action = extra.get("mean_action")
    for i, k in enumerate(offsets):
        s0 = k + model.order  # the first generated frame
        t0 = time.perf_counter()
        out = model.generate(z[:, k:s0], n - s0, gibbs=gibbs, noise=noise, rng=rng)
        t_gen += time.perf_counter() - t0
        frames_made += out.shape[0] * out.shape[1]
        g = norm.invert(out)
        gen[i, :, :s0] = real[:, :s0]
        gen[i, :, s0:] = g
        d = distance(g, real[:, s0:])
        err[i], end[i] = d.mean(1), d[:, -1]
        base["still_mm"].append(float(distance(np.repeat(real[:, s0 - 1:s0], n - s0, 1), real[:, s0:]).mean()))
        if mean_action is not None and mean_action.shape == real.shape[1:]:
            base["mean_action_mm"].append(float(distance(np.repeat(mean_action[None, s0:], len(acts), 0),
                                                         real[:, s0:]).mean()))
        if log:
            log(f"crbm generate: offset {k}: mean error {np.mean(err[i]):.1f} mm over {len(acts)} actions "
                f"(last frame {np.mean(end[i]):.1f} mm)")
    held = np.array([a["participant"] not in train_parts for a in acts])
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    doc = {"model": str(model_path), "data": str(folder), "offsets": offsets, "order": model.order, "gibbs": gibbs, "noise": noise,
           "seed": seed, "train_participants": sorted(train_parts),
           "actions": [{k: a[k] for k in ("name", "participant", "case", "grasp_type", "object", "trial")}
                       | {"held_out": bool(h), "error_mm": [float(e) for e in err[:, j]]}
                       for j, (a, h) in enumerate(zip(acts, held))],
           "error_mm": {"all": [float(np.mean(e)) for e in err],
                        "held_out": [float(np.mean(e[held])) if held.any() else None for e in err],
                        "training": [float(np.mean(e[~held])) if (~held).any() else None for e in err]},
           "end_error_mm": {"held_out": [float(np.mean(e[held])) if held.any() else None for e in end],
                            "training": [float(np.mean(e[~held])) if (~held).any() else None for e in end]},
           "frames_per_s": frames_made / t_gen if t_gen > 0 else None,
           "baselines": {"still_mm": base["still_mm"], "mean_action_mm": base["mean_action_mm"] or None}}
    np.savez(out_dir / "generated.npz", offsets=np.array(offsets), real_m=real, generated_m=gen,
             names=np.array([a["name"] for a in acts]))
    (out_dir / "generate.json").write_text(json.dumps(doc, indent=1))
    from .crbm_plots import plot_generation

    plot_generation(doc, real, gen, acts, out_dir)
    return doc


# -- classify ------------------------------------------------------------------------------------------
def _features(model, norm, acts):
    """Per action: the hidden activations (n - order, hidden) of frames order..n-1, and the
    normalised raw frames (n, 12)."""
    hid = [model.hidden_activations(norm.apply(a["frames"])) for a in acts]
    raw = [norm.apply(a["frames"]) for a in acts]
    return hid, raw


#: the classifiers of ``classify``: name -> (input, hidden units (None: the ``hidden`` asked
#: for), output)
SETUPS = {"crbm": ("hidden", None, "linear"), "crbm_softmax": ("hidden", None, "softmax"),
          "raw_frames": ("raw", None, "linear"), "raw_trajectory": ("trajectory", 0, "softmax")}
#: shares of the action seen by the early classification
EARLY = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)


def classify(model_path, folder, out_dir, *, test=None, targets=TARGETS, hidden: int = 3, epochs: int = 500,
             seed: int = 0, log=None) -> dict:
    """Train the classifiers on the model's training participants, test on ``test`` (default:
    every other participant in ``folder``) (module docstring). Besides the whole action, each
    classifier also decides from the first 10 %, 20 %, ... of it (``early``: the per-frame
    networks from the frames seen so far, the trajectory baseline refitted on each prefix)."""
    from trackers.motion_models.classifiers import FeedForward, confusion

    model, norm, extra = _load_model(model_path)
    train_parts = set(_participants(extra))
    acts = load_actions(folder)
    test_parts = set(test) if test else {a["participant"] for a in acts} - train_parts
    if test_parts & train_parts:
        raise ValueError(f"crbm classify: the test participants {sorted(test_parts & train_parts)} trained the model")
    tr = [a for a in acts if a["participant"] in train_parts]
    te = [a for a in acts if a["participant"] in test_parts]
    if not tr or not te:
        raise DatasetError(f"{folder}: needs actions of the training participants {sorted(train_parts)} and of the "
                           f"test participants {sorted(test_parts) or '(none left)'}")
    hid_tr, raw_tr = _features(model, norm, tr)
    hid_te, raw_te = _features(model, norm, te)
    n, q = raw_tr[0].shape[0], model.order
    doc = {"model": str(model_path), "data": str(folder), "train_participants": sorted(train_parts),
           "test_participants": sorted(test_parts), "train_actions": len(tr), "test_actions": len(te),
           "hidden_units": hidden, "early_fractions": list(EARLY), "targets": {},
           "activation_percentiles": [float(v) for v in np.percentile(np.concatenate(hid_te), [1, 50, 99])]}
    for target in targets:
        classes = sorted({a[target] for a in acts})
        y_tr = np.array([classes.index(a[target]) for a in tr])
        y_te = np.array([classes.index(a[target]) for a in te])
        res = {}
        for key, (inp, nh, output) in SETUPS.items():
            net_for = lambda: FeedForward(len(classes), hidden if nh is None else nh, output)  # noqa: E731
            early = []
            if inp == "trajectory":
                for f in EARLY:
                    m = max(1, int(round(f * n)))
                    net = net_for()
                    net.fit(np.stack([r[:m].ravel() for r in raw_tr]), y_tr, rng=np.random.default_rng(seed),
                            epochs=epochs)
                    pred = np.array([net.predict_action(r[:m].ravel()[None]) for r in raw_te])
                    early.append(float((pred == y_te).mean()))
                outputs = None
            else:
                f_tr, f_te = (hid_tr, hid_te) if inp == "hidden" else ([r[q:] for r in raw_tr], [r[q:] for r in raw_te])
                net = net_for()
                net.fit(np.concatenate(f_tr), np.repeat(y_tr, [len(f) for f in f_tr]), rng=np.random.default_rng(seed),
                        epochs=epochs)
                for f in EARLY:  # frame q + i is row i; the first max(1, f n - q) rows are seen
                    m = max(1, int(round(f * n)) - q)
                    early.append(float((np.array([net.predict_action(x[:m]) for x in f_te]) == y_te).mean()))
                pred = np.array([net.predict_action(x) for x in f_te])
                outputs = [net.frame_output(x).tolist() for x in f_te] if output == "linear" else None
            res[key] = {"accuracy": float((pred == y_te).mean()), "confusion": confusion(y_te, pred, len(classes)).tolist(),
                        "predicted": [classes[p] for p in pred], "early_accuracy": early}
            if outputs is not None:
                res[key]["frame_output"] = outputs
            if log:
                log(f"crbm classify: {target}, {key}: {100 * res[key]['accuracy']:.1f} % of {len(te)} held-out "
                    f"actions (from the first {int(100 * EARLY[1])} %: {100 * early[1]:.1f} %)")
        doc["targets"][target] = {"classes": classes, "truth": [a[target] for a in te], "results": res}
    doc["test_names"] = [a["name"] for a in te]
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "classify.json").write_text(json.dumps(doc, indent=1))
    from .crbm_plots import plot_classification, plot_early

    plot_classification(doc, te, hid_te, out_dir)
    plot_early(doc, out_dir)
    return doc
