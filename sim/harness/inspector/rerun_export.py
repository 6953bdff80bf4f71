"""A sequence as a Rerun recording (``grasp-testbed export-rerun SEQUENCE -o OUT.rrd``), for the
viewer robotics users already have (rerun-sdk; ``rerun OUT.rrd`` opens it).

Entities (world frame: the testbed's, metres, z up):

- ``world/CAMERA``: the camera's pose (``Transform3D``, ``world_from_cam`` of that frame: it
  moves when the rig pans) and ``world/CAMERA/image`` its pinhole (``K`` and the image size,
  OpenCV's axes, right-down-forward);
- ``world/CAMERA/image/rgb`` (``Image``), ``.../depth`` (``DepthImage``, metres; where the
  sequence has depth), ``.../keypoints`` (``Points2D`` at ``keypoints_uv_px`` with the keypoint
  names as labels, coloured by the COCO visibility flag: green visible, orange occluded;
  keypoints outside the image left out), ``.../estimate`` (a tracker's estimate in that
  camera, red, with ``--results``);
- ``world/keypoints`` (``Points3D``, every keypoint's world position, labelled) and
  ``world/estimate`` (the estimate's 3D points, with ``--results``).

Timelines: ``frame`` (the frame index) and ``time`` (the frame's simulated time).

Choice: Rerun's pinhole has no lens distortion, so for a distorted rig (the robot head) the
images and 2D keypoints are the sequence's own (distorted) pixels while Rerun's projection of
the 3D points through the pinhole is the ideal one; both are logged as they are rather than
undistorting the images.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

VIS_COLOURS = {1: (240, 160, 32), 2: (31, 170, 51)}


def export(sequence, out_path, *, results=None, every: int = 1, progress=None) -> Path:
    """Write the recording; returns its path. The file is written under a temporary name and
    moved into place at the end, so an interrupted export leaves no half file under the name."""
    import rerun as rr

    from ...dataset import Sequence
    from ...visibility import stored_flags

    out = Path(out_path)
    if out.suffix != ".rrd":
        raise ValueError(f"{out}: a Rerun recording's name ends in .rrd")
    if out.is_dir():
        raise ValueError(f"{out}: is a folder")
    seq = Sequence(sequence)
    drawer = None
    if results is not None:
        from ..report import ResultsDrawer
        from ..scoring import read_results

        res = read_results(results, sequence)
        drawer = ResultsDrawer(res, Path(results), seq)
    gt = seq.groundtruth
    names = [str(n) for n in gt["keypoint_names"]]
    has_depth = "depth" in seq.meta["images"]
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".part")
    rec = rr.RecordingStream("grasp-testbed", recording_id=f"{Path(sequence).resolve()}")
    rec.save(str(tmp))
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    frames = list(range(0, len(seq), max(1, int(every))))
    try:
        for n, i in enumerate(frames):
            rec.set_time("frame", sequence=i)
            rec.set_time("time", duration=float(gt["time_s"][i]))
            rig = seq.rig_at(i)
            for c, (cam_name, cam) in enumerate(zip(seq.camera_names, rig.cameras)):
                base = f"world/{cam_name}"
                T = np.asarray(cam.world_from_cam, float)
                rec.log(base, rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
                w, h = cam.size_px
                rec.log(f"{base}/image", rr.Pinhole(image_from_camera=np.asarray(cam.K, float), resolution=[w, h],
                                                    camera_xyz=rr.ViewCoordinates.RDF))
                rec.log(f"{base}/image/rgb", rr.Image(seq.image(cam_name, "rgb", i)))
                if has_depth:
                    rec.log(f"{base}/image/depth", rr.DepthImage(seq.image(cam_name, "depth", i), meter=1.0))
                flag = stored_flags(gt, i, c)
                keep = np.flatnonzero(flag > 0)
                rec.log(f"{base}/image/keypoints", rr.Points2D(gt["keypoints_uv_px"][i, c, keep], radii=2.0,
                                                               colors=[VIS_COLOURS[int(flag[k])] for k in keep],
                                                               labels=[names[k] for k in keep]))
                if drawer is not None:
                    uv = drawer.estimate_uv(i, c)
                    if uv is not None:
                        uv = uv[np.isfinite(uv).all(1)]
                        rec.log(f"{base}/image/estimate", rr.Points2D(uv, radii=3.0, colors=[(224, 32, 32)]))
                    else:
                        rec.log(f"{base}/image/estimate", rr.Clear(recursive=False))
            rec.log("world/keypoints", rr.Points3D(gt["keypoints_world_m"][i], radii=0.003, labels=names))
            if drawer is not None:
                pts = drawer.estimate_points_m(i)
                if pts is not None:
                    rec.log("world/estimate", rr.Points3D(pts, radii=0.004, colors=[(224, 32, 32)]))
                else:
                    rec.log("world/estimate", rr.Clear(recursive=False))
            if progress:
                progress(n + 1, len(frames))
        rec.flush()  # blocks until every message is in the file
        rec.disconnect()
    except BaseException:
        try:
            rec.disconnect()
        finally:
            tmp.unlink(missing_ok=True)
        raise
    finally:
        seq.close()
    tmp.replace(out)
    return out


def read_back(path) -> dict:
    """What a recording holds, read with rerun-sdk's own reader: entity path -> the sorted
    ``frame`` indices at which it has data (static data under index -1)."""
    import rerun as rr

    out: dict = {}
    for chunk in rr.chunk.RrdReader(str(path)).stream():
        ent = str(chunk.entity_path)
        frames = _frame_values(chunk)
        out.setdefault(ent, set()).update(frames)
    return {k: sorted(v) for k, v in out.items()}


def component_values(path, entity: str, column: str) -> dict:
    """frame -> the value of one component column (e.g. ``Points2D:positions``,
    ``Image:buffer``) of ``entity`` (``/world/left/image/keypoints``), read with rerun-sdk."""
    import rerun as rr

    out = {}
    for chunk in rr.chunk.RrdReader(str(path)).stream():
        if str(chunk.entity_path) != entity:
            continue
        batch = chunk.to_record_batch()
        names = list(batch.schema.names)
        if column not in names:
            continue
        frames = _frame_values(chunk)
        for f, v in zip(frames, batch.column(names.index(column)).to_pylist()):
            out[f] = v
    return out


def _frame_values(chunk) -> list:
    """The ``frame`` timeline's values of a chunk's rows ([-1] for a static chunk)."""
    batch = chunk.to_record_batch()
    names = list(batch.schema.names)
    if "frame" not in names:
        return [-1] * max(1, batch.num_rows)
    col = "frame"
    return [int(v) for v in batch.column(names.index(col)).to_pylist() if v is not None]
