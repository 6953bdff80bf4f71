"""``report.html``: one self-contained page per ``score`` run and per study.

Self-contained means one file: the plots and frames are PNG data URIs, the style is inline,
there is no script and no external link but the relative links from a study's page to the
pages of its sequences. A page holds

- **score**: what was scored (tracker, parameters, sequence, scenario hash, kind), the summary
  metrics and the consistency verdicts, the comparison with a baseline when one was given,
  the score's plot, the **worst frames** (the estimate drawn over the image, next to the truth
  drawn over the same image), a **strip around each failure** (the frames before and after
  the start of each run of failed frames, with the estimate drawn) and the settings and
  versions the page was made with;
- **study**: the settings, the breakdown points, the plot per swept variable, the aggregate
  table (mean and 95 % interval per value), every sequence's headline metrics with a link to
  its own page, and the worst sequences' worst frames.

What counts as a failed frame, per results kind (the choice is the report's, the scores do
not depend on it): *hand*: lost, or a mean keypoint error above ``LOST_MM`` (40 mm, the
"missed lost" rule of :mod:`.metrics`); *keypoints*: lost, or a mean 3D error above 40 mm, or
a mean 2D error above 20 px in the first camera; *blobs*: any miss or false positive (an
identity present and unmatched, or a hypothesis matched to none), and the same for *boxes* (a
MOTChallenge file). The worst frames are those of
the largest per-frame error (the count of misses and false positives for blobs; a lost frame
is the worst of all).
"""

from __future__ import annotations

import base64
import html
import json
import platform
import time
from pathlib import Path

import numpy as np

from .metrics import LOST_MM

WORST = 3  #: worst frames shown
STRIPS = 3  #: failure strips shown
STRIP_HALF = 2  #: frames either side of a failure's first frame
THUMB_W = 320  #: width of a drawn frame, px
KEYPOINT_FAIL_2D_PX = 20.0

_STYLE = """
body{font-family:system-ui,sans-serif;margin:1.5em;max-width:1200px;color:#222}
h1{font-size:1.4em}h2{font-size:1.15em;border-bottom:1px solid #ccc;margin-top:1.6em}
table{border-collapse:collapse;font-size:.85em;margin:.5em 0}td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}
th{background:#f2f2f2}td.l,th.l{text-align:left}.bad{color:#b00020;font-weight:600}.ok{color:#1b7a1b}
figure{display:inline-block;margin:4px;vertical-align:top}figcaption{font-size:.8em;color:#555;max-width:330px}
img{border:1px solid #ddd}.strip img{width:180px}
"""


def _esc(x) -> str:
    return html.escape(str(x))


def _png_uri(img: np.ndarray) -> str:
    import cv2

    ok, buf = cv2.imencode(".png", cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2BGR))
    if not ok:  # pragma: no cover - OpenCV encodes any uint8 image
        raise ValueError("could not encode a report image")
    return "data:image/png;base64," + base64.b64encode(buf.tobytes()).decode()


def _file_uri(path: Path) -> str | None:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode() if path.is_file() else None


def _fmt(v) -> str:
    if isinstance(v, bool) or v is None:
        return str(v)
    if isinstance(v, float):
        return f"{v:.4g}" if np.isfinite(v) else str(v)
    return str(v)


def _table(rows: list[list], header: list[str], left: int = 1) -> str:
    h = "".join(f"<th class='l'>{_esc(c)}</th>" if i < left else f"<th>{_esc(c)}</th>" for i, c in enumerate(header))
    body = []
    for r in rows:
        body.append("<tr>" + "".join((f"<td class='l'>{c}</td>" if i < left else f"<td>{c}</td>") for i, c in enumerate(r))
                    + "</tr>")
    return f"<table><tr>{h}</tr>{''.join(body)}</table>"


def versions() -> dict:
    """The versions a page (or a benchmark) was made with."""
    import importlib.metadata as md

    out = {"python": platform.python_version(), "platform": platform.platform()}
    for pkg in ("grasp-testbed", "numpy", "mujoco", "opencv-python-headless", "scipy", "motmetrics"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            pass
    return out


def _page(title: str, sections: list[str]) -> str:
    return (f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{_esc(title)}</title>"
            f"<style>{_STYLE}</style></head><body><h1>{_esc(title)}</h1>{''.join(sections)}</body></html>\n")


def _write(path: Path, text: str):
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)


# --------------------------------------------------------------------------- drawing

def _scale(img: np.ndarray):
    import cv2

    s = THUMB_W / img.shape[1]
    return cv2.resize(img, (THUMB_W, max(1, round(img.shape[0] * s))), interpolation=cv2.INTER_AREA), s


def _on_canvas(x, size: int) -> bool:
    """Whether a drawn coordinate is finite and near enough to the image to draw (OpenCV
    refuses coordinates beyond its integer range; a point far outside draws nothing anyway)."""
    return bool(np.isfinite(x)) and -4 * size <= x <= 5 * size


def _draw_points(img, pts, colour, s, label=None):
    import cv2

    out = img.copy()
    h, w = img.shape[:2]
    for p in pts:
        if p is not None and _on_canvas(p[0] * s, w) and _on_canvas(p[1] * s, h):
            cv2.circle(out, (int(round(p[0] * s)), int(round(p[1] * s))), 3, colour, -1, lineType=cv2.LINE_AA)
    if label:
        cv2.putText(out, label, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv2.LINE_AA)
    return out


def _draw_boxes(img, boxes, colour, s, label):
    """MOTChallenge boxes (1-based pixel indices) with their ids."""
    import cv2

    out = img.copy()
    H, W = img.shape[:2]
    for ident, left, top, w, h in boxes:
        x0, y0 = (left - 1) * s, (top - 1) * s
        if not (_on_canvas(x0, W) and _on_canvas(y0, H) and _on_canvas(x0 + w * s, W) and _on_canvas(y0 + h * s, H)):
            continue
        cv2.rectangle(out, (int(round(x0)), int(round(y0))), (int(round(x0 + w * s)), int(round(y0 + h * s))), colour, 1,
                      cv2.LINE_AA)
        cv2.putText(out, str(ident), (int(round(x0)), max(10, int(round(y0)) - 2)), cv2.FONT_HERSHEY_SIMPLEX, 0.35,
                    colour, 1, cv2.LINE_AA)
    cv2.putText(out, label, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv2.LINE_AA)
    return out


PALETTE = np.array([[230, 25, 75], [60, 180, 75], [255, 225, 25], [0, 130, 200], [245, 130, 48], [145, 30, 180],
                     [70, 240, 240], [240, 50, 230], [210, 245, 60], [250, 190, 212]], np.uint8)


def _draw_labels(img, labels, s, label):
    """A label image (0 = none) blended over the image, each id in its own colour."""
    import cv2

    lab = cv2.resize(labels.astype(np.int32), (img.shape[1], img.shape[0]), interpolation=cv2.INTER_NEAREST)
    out = img.copy()
    m = lab > 0
    out[m] = (0.45 * out[m] + 0.55 * PALETTE[(lab[m] - 1) % len(PALETTE)]).astype(np.uint8)
    cv2.putText(out, label, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
    return out


class ResultsDrawer:
    """Draws the estimate and the truth of one results file over its sequence's frames (this
    page's pictures, and the estimate of ``grasp-testbed view``)."""

    def __init__(self, res: dict, res_path: Path, seq):
        self.res, self.seq = res, seq
        self.kind = res.get("kind", "hand")
        self.frames = {fr["frame"]: fr for fr in res["frames"]}
        self.cam = res.get("camera") or seq.camera_names[0]
        self.cam_index = seq.camera_names.index(self.cam)
        gt = seq.groundtruth
        self.names = [str(n) for n in gt["keypoint_names"]]
        self.uv = gt["keypoints_uv_px"]
        self.in_image = gt["keypoints_in_image"]
        self.labels = None
        if self.kind == "boxes":
            from .blob_metrics import read_motchallenge

            self.boxes = read_motchallenge(res["boxes_file"])
            self.truth_boxes = read_motchallenge(res["truth_file"]) if Path(res["truth_file"]).stat().st_size else {}
        if self.kind == "blobs":
            from . import blob_metrics

            lab_path = res_path.with_name(res.get("labels", res_path.with_suffix(".labels.npz").name))
            with np.load(lab_path) as z:
                self.labels = z["labels"]
            skin = list(gt["skin_part_ids"])
            self._skin, self._groups = skin, blob_metrics.identity_groups(gt["part_names"], skin)
        self.named = {n for fr in res["frames"] for n in list(fr.get("keypoints_3d_m") or {})
                      + [m for v in (fr.get("keypoints_2d_px") or {}).values() for m in v]}
        if self.kind == "hand":
            from models.hand.kinematics import POINT_NAMES
            from models.hand.spec import load_spec

            self.spec = load_spec()
            self.hand_idx = [self.names.index(f"hand/{p}") for p in POINT_NAMES]

    def estimate_points_m(self, i):
        """(n, 3) world points of frame ``i``'s estimate (a hand's 21 keypoints, or the
        keypoints a results file gives in 3D), or None (lost, or 2D only)."""
        fr = self.frames.get(i)
        if fr is None or "lost" in fr:
            return None
        if self.kind == "hand":
            from models.hand.kinematics import forward_kinematics

            return forward_kinematics(self.spec, np.asarray(fr["joints_rad"], float),
                                      np.asarray(fr["world_from_hand"], float))["points"].reshape(-1, 3)
        if self.kind == "keypoints":
            k3 = fr.get("keypoints_3d_m") or {}
            return np.array(list(k3.values()), float).reshape(-1, 3) if k3 else None
        return None

    def estimate_uv(self, i, cam_index: int | None = None):
        """(n, 2) pixels of frame ``i``'s estimate in camera ``cam_index`` (default: the
        results' camera), or None where the frame is lost or has nothing in that camera."""
        fr = self.frames.get(i)
        if fr is None or "lost" in fr:
            return None
        ci = self.cam_index if cam_index is None else int(cam_index)
        cam = self.seq.rig_at(i).cameras[ci]
        if self.kind == "hand":
            from models.hand.kinematics import forward_kinematics

            pts = forward_kinematics(self.spec, np.asarray(fr["joints_rad"], float),
                                     np.asarray(fr["world_from_hand"], float))["points"]
            return cam.project(pts)[0]
        if self.kind == "keypoints":
            k2 = (fr.get("keypoints_2d_px") or {}).get(self.seq.camera_names[ci])
            if k2:
                return np.array([k2[n] for n in k2], float)
            k3 = fr.get("keypoints_3d_m") or {}
            return cam.project(np.array(list(k3.values()), float).reshape(-1, 3))[0] if k3 else None
        return None

    def _truth_uv(self, i):
        if self.kind == "hand":
            idx = self.hand_idx
        elif self.kind == "keypoints":  # the keypoints the results name in any frame, as the scores count them
            idx = [k for k, n in enumerate(self.names) if n in self.named]
        else:
            idx = []
        c = self.cam_index
        return [self.uv[i, c, k] if self.in_image[i, c, k] else None for k in idx]

    def estimate(self, i, caption=True) -> np.ndarray:
        img, s = _scale(self.seq.image(self.cam, "rgb", i))
        tag = f"frame {i}: estimate" if caption else f"{i}"
        if self.kind == "boxes":
            return _draw_boxes(img, self.boxes.get(i + 1, []), (255, 40, 40), s, tag)
        if self.kind == "blobs":
            return _draw_labels(img, self.labels[i], s, tag)
        uv = self.estimate_uv(i)
        if uv is None:
            fr = self.frames.get(i)
            why = "lost" if fr is None or "lost" in fr else f"nothing in {self.cam}"
            return _draw_points(img, [], (255, 40, 40), s, f"frame {i}: {why}" if caption else f"{i} {why}")
        return _draw_points(img, list(uv), (255, 40, 40), s, tag)

    def truth(self, i) -> np.ndarray:
        img, s = _scale(self.seq.image(self.cam, "rgb", i))
        if self.kind == "boxes":
            return _draw_boxes(img, self.truth_boxes.get(i + 1, []), (40, 220, 40), s, f"frame {i}: truth")
        if self.kind == "blobs":
            from . import blob_metrics

            ident = blob_metrics.identity_image(self.seq.image(self.cam, "parts", i), self._skin, self._groups)
            return _draw_labels(img, ident, s, f"frame {i}: truth")
        return _draw_points(img, self._truth_uv(i), (40, 220, 40), s, f"frame {i}: truth")


# --------------------------------------------------------------------------- per-frame badness

def frame_badness(res: dict, doc: dict, seq) -> tuple[dict, set]:
    """Per scored frame, how bad it is (larger is worse, inf for lost), and the set of failed
    frames (module docstring)."""
    kind = res.get("kind", "hand")
    bad, failed = {}, set()
    if kind == "hand":
        for r in doc.get("frames", []):
            e = np.inf if r["lost"] else _finite_or_inf(r["keypoint_error_mm"])
            bad[r["frame"]] = e
            if e > LOST_MM:
                failed.add(r["frame"])
    elif kind in ("blobs", "boxes"):
        for r in doc.get("frames", []):
            e = (r["objects"] - r["matched"]) + max(0, r["hypotheses"] - r["matched"])
            bad[r["frame"]] = float(e)
            if e > 0:
                failed.add(r["frame"])
    else:
        gt = seq.groundtruth
        index = {str(n): k for k, n in enumerate(gt["keypoint_names"])}
        cam = seq.camera_names[0]
        for fr in res["frames"]:
            i = fr["frame"]
            if "lost" in fr:
                bad[i] = np.inf
                failed.add(i)
                continue
            e3 = [1000 * np.linalg.norm(np.asarray(p, float) - gt["keypoints_world_m"][i, index[n]])
                  for n, p in (fr.get("keypoints_3d_m") or {}).items() if n in index]
            k2 = (fr.get("keypoints_2d_px") or {}).get(cam) or {}
            e2 = [np.linalg.norm(np.asarray(p, float) - gt["keypoints_uv_px"][i, 0, index[n]])
                  for n, p in k2.items() if n in index and gt["keypoints_in_image"][i, 0, index[n]]]
            m3 = float(np.mean(e3)) if e3 else 0.0
            m2 = float(np.mean(e2)) if e2 else 0.0
            bad[i] = _finite_or_inf(m3 if e3 else m2)
            if not np.isfinite(bad[i]) or m3 > LOST_MM or m2 > KEYPOINT_FAIL_2D_PX:
                failed.add(i)
    return bad, failed


def _finite_or_inf(x) -> float:
    x = float(x)
    return x if np.isfinite(x) else np.inf


def worst_frames(bad: dict, n: int = WORST, apart: int = 2 * STRIP_HALF + 1) -> list[int]:
    """The ``n`` worst frames, at least ``apart`` frames from each other (a run of lost frames
    shows once), worst first; ties go to the earlier frame."""
    out: list[int] = []
    for i in sorted(bad, key=lambda i: (-bad[i], i)):
        if all(abs(i - j) >= apart for j in out):
            out.append(i)
            if len(out) == n:
                break
    return out


def _plot_badness(bad: dict, failed: set, kind: str) -> str | None:
    """A per-frame error plot (for the kinds whose score writes none): data URI."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not bad:
        return None
    frames = sorted(bad)
    y = np.array([bad[i] for i in frames], float)
    fig, ax = plt.subplots(figsize=(8, 2.6))
    ax.plot(frames, np.where(np.isfinite(y), y, np.nan), label="mean error (3D mm, else 2D px)")
    lost = [i for i in frames if not np.isfinite(bad[i])]
    if lost:
        ax.plot(lost, [0] * len(lost), "rx", label="lost")
    bad_f = [i for i in frames if i in failed and np.isfinite(bad[i])]
    if bad_f:
        ax.plot(bad_f, [bad[i] for i in bad_f], "r.", label="failed")
    ax.set_xlabel("frame")
    ax.set_ylabel("error")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(f"{kind}: per-frame error", fontsize=9)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


def failure_starts(failed: set) -> list[int]:
    """The first frame of each run of consecutive failed frames."""
    return [f for f in sorted(failed) if f - 1 not in failed]


# --------------------------------------------------------------------------- pages

def write_score_report(results_path, out_dir, *, regressions: list[str] | None = None,
                       baseline: str | None = None) -> Path:
    """``out_dir/report.html`` for a scored results file (its ``scores.json`` in ``out_dir``)."""
    results_path, out = Path(results_path), Path(out_dir)
    doc = json.loads((out / "scores.json").read_text())
    s = doc["summary"]
    if s.get("kind") == "boxes":  # a MOTChallenge file: its frames are the scores' frames
        res = {"kind": "boxes", "tracker": s["tracker"], "sequence": s["sequence"], "camera": s["camera"],
               "boxes_file": str(results_path), "truth_file": str(out / "gt.txt"),
               "frames": [{"frame": r["frame"]} for r in doc["frames"]]}
    else:
        res = json.loads(results_path.read_text())
    sections = []
    prov = [["tracker", _esc(s.get("tracker"))], ["kind", _esc(s.get("kind"))],
            ["parameters", _esc(json.dumps(s.get("params", {})))], ["sequence", _esc(s.get("sequence"))],
            ["scenario SHA-256", _esc(s.get("scenario_sha256"))], ["results", _esc(results_path)],
            ["init", _esc(s.get("init", res.get("init")))]]
    sections.append("<h2>What was scored</h2>" + _table(prov, ["", ""], left=2))
    headline = [[_esc(k), _esc(_fmt(v))] for k, v in s.items() if isinstance(v, (int, float, str)) and not isinstance(v, bool)
                and k not in ("tracker", "kind", "sequence", "scenario_sha256")]
    verdicts = []
    for key in ("nees_consistency", "nees_position_consistency", "nees_rotation_consistency", "nis_consistency"):
        if s.get(key):
            cls = "ok" if s[key] == "consistent" else "bad"
            iv = s.get(key.replace("_consistency", "_interval"))
            within = f" (mean {_fmt(s.get(key.replace('_consistency', '_mean')))}; 95 % interval {_fmt(iv[0])}-{_fmt(iv[1])})" if iv else ""
            verdicts.append(f"<p>{_esc(key)}: <span class='{cls}'>{_esc(s[key])}</span>{_esc(within)}</p>")
    sections.append("<h2>Summary</h2>" + _table(headline, ["metric", "value"]) + "".join(verdicts))
    if baseline is not None:
        if regressions:
            items = "".join(f"<li class='bad'>{_esc(r)}</li>" for r in regressions)
            sections.append(f"<h2>Against the baseline</h2><p>{_esc(baseline)}: {len(regressions)} regression(s)</p><ul>{items}</ul>")
        else:
            sections.append(f"<h2>Against the baseline</h2><p class='ok'>{_esc(baseline)}: no regression</p>")
    plot = next((p for p in (out / "errors.png", out / "blobs.png") if p.is_file()), None)
    if plot is not None:
        sections.append(f"<h2>Over time</h2><img alt='{_esc(plot.name)}' src='{_file_uri(plot)}'>")
    try:
        sections += _frame_sections(res, doc, results_path, plot)
    except Exception as e:  # noqa: BLE001 - a page without frames is better than no page
        sections.append(f"<h2>Frames</h2><p class='bad'>the frames could not be drawn: {_esc(e.__class__.__name__)}: "
                        f"{_esc(str(e).splitlines()[0] if str(e) else '')}</p>")
    sections.append(_settings_section({"results": str(results_path), "scored": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())}))
    path = out / "report.html"
    _write(path, _page(f"{s.get('tracker')} on {Path(str(s.get('sequence'))).name}", sections))
    return path


def _frame_sections(res: dict, doc: dict, results_path: Path, plot) -> list[str]:
    """The per-frame plot (where the score drew none), the worst frames and the failure strips."""
    from ..dataset import Sequence

    sections = []
    seq = Sequence(res["sequence"])
    try:
        bad, failed = frame_badness(res, doc, seq)
        if plot is None:
            uri = _plot_badness(bad, failed, res.get("kind", "hand"))
            if uri:
                sections.append(f"<h2>Over time</h2><img alt='per-frame error' src='{uri}'>")
        drawer = ResultsDrawer(res, results_path, seq)
        worst = worst_frames(bad)
        figs = []
        for i in worst:
            cap = f"frame {i}: " + ("lost" if not np.isfinite(bad[i]) else f"error {bad[i]:.3g}")
            figs.append(f"<figure><img alt='estimate, frame {i}' src='{_png_uri(drawer.estimate(i))}'>"
                        f"<img alt='truth, frame {i}' src='{_png_uri(drawer.truth(i))}'>"
                        f"<figcaption>{_esc(cap)} (left: the estimate, red; right: the truth, green)</figcaption></figure>")
        sections.append(f"<h2>Worst frames (camera {_esc(drawer.cam)})</h2>" + ("".join(figs) or "<p>no frames</p>"))
        starts = failure_starts(failed)
        strips = []
        n_frames = len(seq)
        for f0 in starts[:STRIPS]:
            frames = [i for i in range(f0 - STRIP_HALF, f0 + STRIP_HALF + 1) if 0 <= i < n_frames and i in drawer.frames]
            imgs = "".join(f"<img alt='frame {i}' src='{_png_uri(drawer.estimate(i, caption=False))}'>" for i in frames)
            strips.append(f"<div class='strip'><p>failure from frame {f0}:</p>{imgs}</div>")
        text = (f"<p>{len(failed)} failed frames in {len(starts)} run(s); the first {min(STRIPS, len(starts))} shown, "
                f"{STRIP_HALF} frames either side of each start.</p>" if starts else "<p class='ok'>no failed frame</p>")
        sections.append("<h2>Around each failure</h2>" + text + "".join(strips))
    finally:
        seq.close()
    return sections


def _settings_section(settings: dict) -> str:
    rows = [[_esc(k), _esc(v if isinstance(v, str) else json.dumps(v))] for k, v in settings.items()]
    rows += [[_esc(k), _esc(v)] for k, v in versions().items()]
    return "<h2>Settings and versions</h2>" + _table(rows, ["", ""], left=2)


def write_study_report(out_dir, *, headline: tuple[str, ...] = ()) -> Path:
    """``out_dir/report.html`` for a finished study (its study.json, CSVs and PNGs)."""
    import csv

    out = Path(out_dir)
    study = json.loads((out / "study.json").read_text())
    with open(out / "study.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    with open(out / "aggregate.csv", newline="") as f:
        agg = list(csv.DictReader(f))
    sections = []
    settings = {k: study[k] for k in ("tracker", "params", "init", "train", "only") if k in study}
    settings["set"] = study["set"].get("source", study["set"].get("name"))
    sections.append("<h2>Study</h2>" + _table([[_esc(k), _esc(v if isinstance(v, str) else json.dumps(v))]
                                                for k, v in settings.items()], ["", ""], left=2)
                    + f"<p>{len(rows)} sequences scored" + (f", <span class='bad'>{len(study.get('failed', []))} failed</span>"
                                                            if study.get("failed") else "") + ".</p>")
    if study.get("breakdown"):
        bd = [[_esc(axis), _esc(f"{b['metric']} {b['op']} {b['threshold']:g}"),
               _esc("not reached" if b["value"] is None else json.dumps(b["value"]))]
              for axis, b in study["breakdown"].items()]
        sections.append("<h2>Breakdown points</h2>" + _table(bd, ["variable", "rule", "first value where it holds"], left=3))
    for axis in study["variables"]:
        png = out / f"{study['set']['name']}_{axis.split('.')[-1]}.png"
        uri = _file_uri(png)
        if uri:
            sections.append(f"<h2>Against {_esc(axis)}</h2><img alt='{_esc(png.name)}' src='{uri}'>")
        metrics = [m for m in headline if any(a["metric"] == m for a in agg)] or sorted({a["metric"] for a in agg})[:6]
        values = [a["value"] for a in agg if a["variable"] == axis and a["metric"] == metrics[0]] if metrics else []
        table = []
        for v in values:
            cells = [_esc(v)]
            for m in metrics:
                a = next((a for a in agg if a["variable"] == axis and a["value"] == v and a["metric"] == m), None)
                cells.append("" if a is None else _esc(f"{float(a['mean']):.4g}" + (f" ± {float(a['ci95']):.2g}" if a["ci95"] else "")
                                                       + f" (n={a['n']})"))
            table.append(cells)
        if table:
            sections.append(_table(table, [axis, *metrics]))
    metric = headline[0] if headline and rows and headline[0] in rows[0] else None
    seq_rows = []
    for r in rows:
        link = f"<a href='scores/{_esc(r['name'])}/report.html'>{_esc(r['name'])}</a>"
        seq_rows.append([link, *[_esc(_fmt(_num(r.get(m)))) for m in headline if rows and m in rows[0]]])
    sections.append("<h2>Sequences</h2>" + _table(seq_rows, ["sequence", *[m for m in headline if rows and m in rows[0]]]))
    if metric is not None:
        higher_is_worse = metric not in ("mota", "idf1", "hota") and not metric.startswith(("share_", "pck"))
        def worse(r):  # a sequence without the metric (lost in every frame) is the worst
            v = _num(r.get(metric))
            return (np.inf if not np.isfinite(v) else (v if higher_is_worse else -v), _num(r.get("lost_frames")) or 0.0)

        ranked = sorted(rows, key=worse, reverse=True)
        figs = []
        for r in ranked[:WORST]:
            page = out / "scores" / r["name"] / "report.html"
            img = _first_worst_image(page)
            if img:
                figs.append(f"<figure><img alt='worst frame of {_esc(r['name'])}' src='{img}'><figcaption>"
                            f"<a href='scores/{_esc(r['name'])}/report.html'>{_esc(r['name'])}</a>: {_esc(metric)} "
                            f"{_esc(_fmt(_num(r.get(metric))))}</figcaption></figure>")
        sections.append(f"<h2>Worst sequences by {_esc(metric)}</h2>" + ("".join(figs) or "<p>no frames</p>"))
    failed = study.get("failed") or []
    if failed:
        sections.append("<h2>Failed sequences</h2><ul>" + "".join(f"<li class='bad'>{_esc(f['name'])}: {_esc(f['error'])}</li>"
                                                            for f in failed) + "</ul>")
    sections.append(_settings_section({"study": str(out), "written": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())}))
    path = out / "report.html"
    _write(path, _page(f"Study: {study['tracker']} on {study['set'].get('name')}", sections))
    return path


def _num(x) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return float("nan")


def _first_worst_image(page: Path) -> str | None:
    """The first drawn frame (the worst estimate) of a score page, as its data URI."""
    if not page.is_file():
        return None
    text = page.read_text(encoding="utf-8")
    at = text.find("<h2>Worst frames")
    at = text.find("src='data:image/png;base64,", at) if at >= 0 else -1
    if at < 0:
        return None
    start = at + len("src='")
    return text[start:text.index("'", start)]
