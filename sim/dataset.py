"""The sequence folder: writing (atomic, resumable), reading (lazy), verifying.

Layout (FORMAT.md is the full description, enough to read a sequence without this package)::

    SEQ/
      meta.json            resolved scenario, seed, versions, GL backend, part table, ...
      scenario.yaml        the fully resolved scenario (re-runnable)
      calib.yaml           OpenCV FileStorage: K, D, R, T, R1, R2, P1, P2, Q, poses
      groundtruth.npz      arrays, np.load(..., allow_pickle=False)
      left/rgb/000000.png  8-bit RGB              (and right/...)
      left/depth/000000.png  uint16, depth along the optical axis in units of 0.1 mm
      left/parts/000000.png  uint8 part ids (meta.json "part_names")
      manifest.json        SHA-256 of every other file

Atomicity. A sequence is generated in a hidden sibling folder ``.SEQ.partial`` and renamed
to ``SEQ`` only once the manifest is written, so a folder named ``SEQ`` is always complete.
Every file is written to a temporary name and renamed, and a frame counts as done only when
its ground-truth chunk ``gt/NNNNNN.npz`` (written after its images) exists. Running the same
command again resumes: finished frames are kept and only the rest is rendered.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import shutil
import threading
import time
import zipfile
import zlib
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np
import yaml

from models.camera import Camera, StereoRig
from models.frame import Frame

DEPTH_UNIT_M = 1e-4  # one uint16 step of a depth PNG
DEPTH_MAX_M = 65535 * DEPTH_UNIT_M  # deeper surfaces saturate at 65535
KINDS = ("rgb", "depth", "parts")
FORMAT_VERSION = 1


class DatasetError(RuntimeError):
    """A sequence folder is missing, incomplete, corrupt or in the way."""


class SequenceBusy(DatasetError):
    """Another process is generating the same sequence folder right now."""


def depth_to_png(depth_m: np.ndarray) -> np.ndarray:
    """float32 metres -> uint16 in 0.1 mm units (0 = no surface, 65535 = >= 6.5535 m)."""
    return np.clip(np.rint(depth_m / DEPTH_UNIT_M), 0, 65535).astype(np.uint16)


def depth_from_png(raw: np.ndarray) -> np.ndarray:
    return raw.astype(np.float32) * np.float32(DEPTH_UNIT_M)


def _atomic_write_bytes(path: Path, data: bytes):
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(data)
    os.replace(tmp, path)


#: zlib level, strategy and one fixed PNG row filter per image kind, measured on demo frames
#: at 640x480 (fixing the filter skips libpng's per-row filter search, which costs more than
#: the compression): noisy colour Huffman-only with the 'average' filter, 7 ms and 300 KB
#: (libpng's defaults: 18 ms, 386 KB); smooth depth 'filtered' with 'sub', 2.5 ms and 60 KB;
#: part ids run-length with 'up', 0.5 ms and 2 KB.
PNG_PARAMS = {
    "rgb": [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY,
            cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_AVG],
    "depth": [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_FILTERED,
              cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_SUB],
    "parts": [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_RLE,
              cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_UP],
}


try:  # Rich Geldreich's fpng: colour PNGs 5x faster than libpng, about 40 % larger (BENCHMARKS.md)
    import fpng as _fpng
except ImportError:  # a platform without its wheel: libpng (OpenCV) for every image
    _fpng = None

#: Encoders of colour images (``outputs.rgb_png``): ``fast`` fpng (6x faster to write than
#: ``compact`` on the demo frames, 1.4 ms against 7.6 ms, files 40 % larger: 440 KB against
#: 314 KB; libpng where fpng is not installed), ``compact`` libpng with :data:`PNG_PARAMS`.
#: Both are lossless standard PNG: a reader cannot tell them apart but by size.
RGB_PNG = ("fast", "compact")


def _write_png(path: Path, img: np.ndarray, kind: str = "rgb", *, rgb_png: str = "compact"):
    if kind == "rgb" and rgb_png == "fast" and _fpng is not None:
        _atomic_write_bytes(path, _fpng.from_ndarray(np.ascontiguousarray(img)))
        return
    if img.ndim == 3:
        img = img[..., ::-1]  # RGB -> OpenCV's BGR
    ok, buf = cv2.imencode(".png", img, PNG_PARAMS[kind])
    if not ok:
        raise DatasetError(f"{path}: PNG encoding failed")
    _atomic_write_bytes(path, buf.tobytes())


def _save_npz(path: Path, arrays: dict):
    # written through a file object, so NumPy does not append ".npz" to the temporary name:
    # a half-written file never looks like a finished frame's ground truth
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        np.savez(f, **arrays)
    os.replace(tmp, path)


def frame_name(i: int) -> str:
    return f"{i:06d}"


def write_calib(path: Path, rig: StereoRig):
    """calib.yaml via cv2.FileStorage (readable by OpenCV in any language)."""
    rect = rig.rectification()
    T = rig.right_from_left
    tmp = str(path) + ".tmp.yaml"
    fs = cv2.FileStorage(tmp, cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", rig.left.width)
    fs.write("image_height", rig.left.height)
    for cam in rig.cameras:
        fs.write(f"K_{cam.name}", np.asarray(cam.K))
        fs.write(f"D_{cam.name}", np.asarray(cam.dist).reshape(1, 5))
        fs.write(f"world_from_{cam.name}", np.asarray(cam.world_from_cam))
    fs.write("R", T[:3, :3])
    fs.write("T", T[:3, 3].reshape(3, 1))
    for k in ("R1", "R2", "P1", "P2", "Q"):
        fs.write(k, np.asarray(getattr(rect, k)))
    fs.release()
    os.replace(tmp, path)
    # the same numbers as plain JSON, for readers without OpenCV (a YAML parser cannot read
    # FileStorage's !!opencv-matrix tags)
    doc = {"image_width": rig.left.width, "image_height": rig.left.height}
    for cam in rig.cameras:
        doc |= {f"K_{cam.name}": np.asarray(cam.K).tolist(), f"D_{cam.name}": np.asarray(cam.dist).tolist(),
                f"world_from_{cam.name}": np.asarray(cam.world_from_cam).tolist()}
    doc |= {"R": T[:3, :3].tolist(), "T": T[:3, 3].tolist()}
    doc |= {k: np.asarray(getattr(rect, k)).tolist() for k in ("R1", "R2", "P1", "P2", "Q")}
    _atomic_write_bytes(path.with_suffix(".json"), json.dumps(doc, indent=1).encode())


def read_calib(path: Path) -> StereoRig:
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
        if not fs.isOpened():
            raise DatasetError(f"{path}: cannot read calibration")
        w, h = int(fs.getNode("image_width").real()), int(fs.getNode("image_height").real())
        cams = []
        for name in ("left", "right"):
            cams.append(Camera(name, fs.getNode(f"K_{name}").mat(), fs.getNode(f"D_{name}").mat().ravel(),
                               fs.getNode(f"world_from_{name}").mat(), (w, h)))
        fs.release()
    except (cv2.error, SystemError, ValueError, TypeError, AttributeError) as e:
        raise DatasetError(f"{path}: not a valid calibration file ({e.__class__.__name__})") from None
    return StereoRig(*cams)


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


#: niceness added to the writer threads (Linux): rendering, which the next frame waits for, gets the
#: cores first, and the writers take the time the renderer leaves (BENCHMARKS.md)
WRITER_NICENESS = 10


def _yield_to_rendering():
    """Thread initializer of the writers: lower this thread's scheduling priority (Linux, where a
    thread's id is a task id; elsewhere, or where it is not permitted, nothing changes)."""
    try:
        tid = threading.get_native_id()
        os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + WRITER_NICENESS))
    except (AttributeError, OSError):
        pass


class SequenceWriter:
    """Writes one sequence into ``.NAME.partial`` and publishes it as ``NAME``.

    ``resolved_yaml`` identifies the job: a partial folder left by the same resolved scenario
    is resumed; one left by a different scenario is an error (nothing is deleted).

    One writer at a time: the writer holds an exclusive lock (``flock``) on the partial folder
    from its creation until the sequence is published (or the writer fails, or its process
    ends), and a second writer of the same folder, in this process or another, raises
    :class:`SequenceBusy` before touching anything (two studies sharing a ``--sequences``
    folder rendered the same sequence into one partial folder and one of them failed on the
    other's temporary files).
    """

    def __init__(self, out_dir: Path, resolved_yaml: str, camera_names, *, outputs: dict, workers: int = 2):
        self.out_dir = Path(out_dir)
        self.partial = self.out_dir.parent / f".{self.out_dir.name}.partial"
        self.cameras = list(camera_names)
        self.kinds = [k for k, key in (("rgb", "rgb"), ("depth", "depth"), ("parts", "segmentation")) if outputs[key]]
        self.rgb_png = outputs.get("rgb_png", "compact")
        if self.out_dir.exists():
            raise DatasetError(f"{self.out_dir}: already exists (delete it or choose another -o)")
        job = self.partial / "scenario.yaml"
        if self.partial.exists():
            # a run killed before it wrote its scenario file has written nothing else that counts
            # (frames are written after it): such a partial folder is taken over, not refused
            unclaimed = not job.exists() and not any((self.partial / "gt").glob("*.npz"))
            if not unclaimed and (not job.is_file() or job.read_text() != resolved_yaml):
                raise DatasetError(f"{self.partial}: an unfinished generation of a different scenario is in the way; "
                                   "delete it or choose another -o")
        else:
            self.partial.mkdir(parents=True, exist_ok=True)
        self._lock_fd = os.open(self.partial, os.O_RDONLY)
        try:
            fcntl.flock(self._lock_fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self._lock_fd)
            self._lock_fd = None
            raise SequenceBusy(f"{self.out_dir}: being generated by another process right now; wait for it to "
                               "finish, or choose another -o") from None
        for cam in self.cameras:
            for kind in self.kinds:
                (self.partial / cam / kind).mkdir(parents=True, exist_ok=True)
        (self.partial / "gt").mkdir(exist_ok=True)
        if not job.is_file():
            _atomic_write_bytes(job, resolved_yaml.encode())
        self._pool = ThreadPoolExecutor(max_workers=workers, initializer=_yield_to_rendering)
        self._pending: list[Future] = []
        self.max_pending = 4 * workers
        self.encode_s = 0.0  # develop, image truth, encode and write, summed over worker threads
        self.wait_s = 0.0  # time the caller waited for a free slot
        self._lock = threading.Lock()

    def frame_done(self, i: int) -> bool:
        return (self.partial / "gt" / f"{frame_name(i)}.npz").is_file()

    def release(self):
        """Give up the folder's lock (:meth:`finish` does, after publishing; a failed
        generation must, so that a later writer can resume it)."""
        fd, self._lock_fd = getattr(self, "_lock_fd", None), None
        if fd is not None:
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)

    def __del__(self):
        self.release()

    def write_frame(self, i: int, make):
        """Queue frame ``i``: on a worker thread, ``make()`` returns ``(views, gt)`` (one View
        per camera and the ground-truth dict), whose images are then written and, last, the
        ground truth. OpenCV and NumPy release the GIL, so this overlaps the caller's
        rendering."""
        t0 = time.perf_counter()
        still = []
        for f in self._pending:
            if f.done():
                f.result()  # re-raise a worker's error here
            else:
                still.append(f)
        self._pending = still
        while len(self._pending) >= self.max_pending:
            self._pending.pop(0).result()
        self.wait_s += time.perf_counter() - t0
        self._pending.append(self._pool.submit(self._write_frame, i, make))

    def _write_frame(self, i, make):
        t0 = time.perf_counter()
        views, gt = make()
        self._write_frame_files(i, views, gt)
        with self._lock:
            self.encode_s += time.perf_counter() - t0

    def _write_frame_files(self, i, views, gt):
        name = frame_name(i)
        for cam, v in zip(self.cameras, views):
            for kind in self.kinds:
                img = v.rgb if kind == "rgb" else depth_to_png(v.depth_m) if kind == "depth" else v.parts
                _write_png(self.partial / cam / kind / f"{name}.png", img, kind, rgb_png=self.rgb_png)
        _save_npz(self.partial / "gt" / f"{name}.npz", gt)

    def flush(self):
        for f in self._pending:
            f.result()
        self._pending = []

    def close(self):
        try:
            self.flush()
        finally:
            self._pool.shutdown(wait=True)

    def finish(self, n_frames: int, static_gt: dict, meta: dict, *, rig: StereoRig, stack) -> Path:
        """Assemble ground truth, write meta, calibration and manifest, and publish; the lock
        is given up after the rename, whatever happens."""
        try:
            return self._finish(n_frames, static_gt, meta, rig=rig, stack=stack)
        finally:
            self.release()

    def _finish(self, n_frames, static_gt, meta, *, rig, stack) -> Path:
        self.close()
        chunks = []
        for i in range(n_frames):
            p = self.partial / "gt" / f"{frame_name(i)}.npz"
            with np.load(p, allow_pickle=False) as z:
                chunks.append({k: z[k] for k in z.files})
        _save_npz(self.partial / "groundtruth.npz", stack(chunks, static_gt))
        write_calib(self.partial / "calib.yaml", rig)
        meta = dict(meta, format_version=FORMAT_VERSION, frame_count=n_frames, cameras=self.cameras, images=self.kinds,
                    depth_unit_m=DEPTH_UNIT_M)
        _atomic_write_bytes(self.partial / "meta.json", json.dumps(meta, indent=2, sort_keys=False).encode())
        shutil.rmtree(self.partial / "gt")
        # a run that died between writing the manifest and the rename left a stale one
        for stale in [self.partial / "manifest.json", *self.partial.rglob("*.tmp*")]:
            stale.unlink(missing_ok=True)
        files = sorted(p for p in self.partial.rglob("*") if p.is_file())
        manifest = {str(p.relative_to(self.partial)): sha256(p) for p in files}
        _atomic_write_bytes(self.partial / "manifest.json", json.dumps({"sha256": manifest}, indent=1).encode())
        os.replace(self.partial, self.out_dir)
        return self.out_dir


def verify(path: Path) -> list[str]:
    """Problems found in a sequence folder (empty list: complete and intact)."""
    path = Path(path)
    if not path.is_dir():
        return [f"{path}: not a folder"]
    mpath = path / "manifest.json"
    if not mpath.is_file():
        return [f"{path}: no manifest.json (an incomplete or interrupted sequence)"]
    try:
        manifest = json.loads(mpath.read_text())["sha256"]
    except (ValueError, KeyError):
        return [f"{mpath}: unreadable manifest"]
    problems = []
    present = {str(p.relative_to(path)) for p in path.rglob("*") if p.is_file()} - {"manifest.json"}
    for rel in sorted(set(manifest) - present):
        problems.append(f"{rel}: missing")
    for rel in sorted(present - set(manifest)):
        problems.append(f"{rel}: not in the manifest")
    for rel in sorted(set(manifest) & present):
        if sha256(path / rel) != manifest[rel]:
            problems.append(f"{rel}: SHA-256 differs from the manifest")
    return problems


class GroundTruthFile:
    """``groundtruth.npz`` opened lazily (``np.load``), as a read-only mapping of array names to
    arrays: ``gt["keypoints_world_m"]``, ``"name" in gt``, ``gt.files``. A damaged file (a
    truncated zip member, a corrupt array) raises DatasetError naming the file and the array
    instead of numpy's or zipfile's exceptions."""

    def __init__(self, path):
        self.path = Path(path)
        self._npz = np.load(self.path, allow_pickle=False)

    @property
    def files(self) -> list[str]:
        return list(self._npz.files)

    def __contains__(self, key) -> bool:
        return key in self._npz.files

    def __iter__(self):
        return iter(self._npz.files)

    def __len__(self):
        return len(self._npz.files)

    def keys(self):
        return self._npz.files

    def __getitem__(self, key):
        if key not in self._npz.files:
            raise KeyError(f"{self.path}: no array {key!r}")
        try:
            return self._npz[key]
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as e:
            raise DatasetError(f"{self.path}: {key}: damaged ({e.__class__.__name__}: {str(e)[:80]}); "
                               "run 'grasp-testbed verify' on the sequence") from None

    def get(self, key, default=None):
        return self[key] if key in self else default

    def close(self):
        self._npz.close()


class Sequence:
    """A sequence folder, opened lazily: images are read when asked for."""

    def __init__(self, path):
        self.path = Path(path)
        if not self.path.exists():
            raise DatasetError(f"{self.path}: not found")
        if not self.path.is_dir():
            raise DatasetError(f"{self.path}: not a sequence folder (a file)")
        if not (self.path / "manifest.json").is_file():
            raise DatasetError(f"{self.path}: not a complete sequence (no manifest.json)")
        try:
            self.meta = json.loads((self.path / "meta.json").read_text())
            self.meta["frame_count"], self.meta["cameras"], self.meta["images"]
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise DatasetError(f"{self.path / 'meta.json'}: missing or not valid ({e.__class__.__name__})") from None
        self.rig = read_calib(self.path / "calib.yaml")
        self._gt = None

    def __len__(self):
        return int(self.meta["frame_count"])

    @property
    def camera_names(self) -> list[str]:
        return list(self.meta["cameras"])

    @property
    def scenario(self) -> dict:
        return yaml.safe_load((self.path / "scenario.yaml").read_text())

    @property
    def groundtruth(self) -> "GroundTruthFile":
        """The ground-truth arrays (a read-only mapping; arrays load on first access, and a
        damaged one raises DatasetError naming the file and the array)."""
        if self._gt is None:
            p = self.path / "groundtruth.npz"
            try:
                self._gt = GroundTruthFile(p)
            except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
                raise DatasetError(f"{p}: missing or not a valid .npz file ({e.__class__.__name__})") from None
        return self._gt

    def image(self, camera: str, kind: str, index: int) -> np.ndarray:
        """``rgb`` (H, W, 3) uint8, ``depth`` (H, W) float32 metres, ``parts`` (H, W) uint8."""
        if kind not in self.meta["images"]:
            raise DatasetError(f"{self.path}: this sequence has no {kind} images")
        p = self.path / camera / kind / f"{frame_name(index)}.png"
        img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise DatasetError(f"{p}: missing or unreadable")
        if kind == "rgb":
            return np.ascontiguousarray(img[..., ::-1])
        if kind == "depth":
            return depth_from_png(img)
        return img

    def rig_at(self, index: int) -> StereoRig:
        """The calibrated cameras at frame ``index``: ``calib.yaml``'s rig moved to the frame's
        camera poses (``camera_world_from_cam`` of the ground truth; they change only when
        the rig pans)."""
        gt = self.groundtruth
        if "camera_world_from_cam" not in gt:
            return self.rig
        poses = gt["camera_world_from_cam"][index]
        return StereoRig(*(c.with_pose(T) for c, T in zip(self.rig.cameras, poses)))

    def frame(self, index: int, kind: str = "rgb", *, odometry: bool = True) -> Frame:
        """Frame ``index``: its time, its ``kind`` images of every camera and, with
        ``odometry``, the rig at that frame (:meth:`rig_at`)."""
        t = float(self.groundtruth["time_s"][index])
        return Frame(index, t, {c: self.image(c, kind, index) for c in self.camera_names},
                     self.rig_at(index) if odometry else None)

    def frames(self, kind: str = "rgb"):
        for i in range(len(self)):
            yield self.frame(i, kind)

    def close(self):
        if self._gt is not None:
            self._gt.close()
            self._gt = None
