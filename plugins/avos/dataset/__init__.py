"""AVD-format scans (docs/guides/task.md, "Scans on disk"): read them (:mod:`.scan`, :mod:`.world`), write them
(:mod:`.writer`) and describe a world (:mod:`.stats`; :mod:`.world_stats` for ``avos world-stats``)."""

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
