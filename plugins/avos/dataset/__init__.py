"""AVD-format scans (docs/task.md, "Scans on disk"): read them (:mod:`.scan`, :mod:`.world`) and write them
(:mod:`.writer`)."""

from avos.dataset.scan import DEFAULT_INTRINSICS, Intrinsics, Scan, load_scan
from avos.dataset.world import World, open_world
from avos.dataset.writer import MOVE_NAMES, write_instance_id_map, write_scan_metadata

__all__ = [
    "DEFAULT_INTRINSICS",
    "MOVE_NAMES",
    "Intrinsics",
    "Scan",
    "World",
    "load_scan",
    "open_world",
    "write_instance_id_map",
    "write_scan_metadata",
]
