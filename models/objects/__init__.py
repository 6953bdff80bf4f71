"""The objects of the grasp study (section 3.3 of the report): one MJCF file per type, each
with one top-level body and named sites (its keypoints)."""

from pathlib import Path

#: Folder of the object files.
OBJECTS_DIR = Path(__file__).resolve().parent
#: The shipped object types (``objects[i].type`` of a scenario; ``mjcf`` is a user's file).
OBJECT_TYPES = ("cup", "cylinder", "box", "matchbox")


def object_path(type_: str) -> Path:
    """The MJCF file of a shipped object type; raises ValueError for an unknown type."""
    if type_ not in OBJECT_TYPES:
        raise ValueError(f"unknown object type {type_!r} (known: {', '.join(OBJECT_TYPES)})")
    return OBJECTS_DIR / f"{type_}.xml"
