"""One synthetic scan: lay out, arrange, render every pose and write it in the AVD format."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np
from avos.dataset.instances import INSTANCE_IDS, INSTANCE_NAMES, TEST_OBJECTS, box_difficulty, image_name
from avos.dataset.writer import write_scan_metadata
from avos.fileio import atomic_path
from avos.synthetic import appearance as look
from avos.synthetic.layout import Apartment, Arrangement, arrange, make_apartment
from avos.synthetic.posegraph import HEADINGS, build_pose_graph
from avos.synthetic.render import Camera, Renderer
from avos.synthetic.scene import build_scene, free_floor

CAMERA_HEIGHT = 1.0  # metres
HFOV = 84.0  # degrees, as AVD's Kinect
# The depth sensor reads nothing nearer (those pixels are holes, as on a real sensor). Positions keep ROBOT_RADIUS
# (0.2 m, on a 0.05 m grid) from walls and furniture, so every view sees something beyond 0.15 m: this limit,
# nearer than a Kinect's (about 0.4 m), leaves no view without any depth.
MIN_DEPTH_M = 0.1
MAX_DEPTH_MM = 10000
GAMMA = np.clip((np.arange(256) / 255.0) ** (1 / 1.15) * 255, 0, 255).astype(np.uint8)  # display gamma


@dataclass(frozen=True)
class ScanSpec:
    """What one scan is: which home, which arrangement, how big, how rendered."""

    home: int
    arrangement: int  # 1, or 2..9 for a further arrangement of the same home (see avos.synthetic.world)
    difficulty: str
    seed: int  # the world seed
    width: int
    height: int
    scale: float = 1.0  # shrinks the apartment (tiny worlds)
    spacing: float = 0.4  # metres between positions
    min_pixels: int = 6  # smallest visible area (px) that gets a ground-truth box

    @property
    def name(self) -> str:
        return f"Home_{self.home:03d}_{self.arrangement}"


def _rngs(spec: ScanSpec) -> dict[str, np.random.Generator]:
    """Independent random streams: per home (layout, look, arrangement 1) and per scan (its rearrangement, lights,
    positions, noise). Arrangement ``k`` rearranges with the home's child stream ``k + 1``: spawning more children
    leaves the first ones as they were, so adding arrangements changes no existing scan."""
    home = np.random.SeedSequence([spec.seed, spec.home])
    children = [np.random.default_rng(s) for s in home.spawn(spec.arrangement + 2)]
    scan = np.random.SeedSequence([spec.seed, spec.home, spec.arrangement])
    lights, positions, noise = (np.random.default_rng(s) for s in scan.spawn(3))
    return dict(layout=children[0], look=children[1], arr1=children[2], rearrange=children[spec.arrangement + 1],
                lights=lights, positions=positions, noise=noise)  # fmt: skip


def scan_instances(rng: np.random.Generator) -> list[int]:
    """The instances of a home: every test object, then others up to 10–18 in all."""
    ids = [INSTANCE_IDS[n] for n in TEST_OBJECTS]
    others = [i for i in range(1, len(INSTANCE_NAMES) + 1) if i not in ids]
    extra = int(rng.integers(10, 19)) - len(ids)
    return sorted(ids + [int(i) for i in rng.choice(others, size=extra, replace=False)])


def layout_scan(spec: ScanSpec) -> tuple[Apartment, Arrangement, dict[str, np.random.Generator]]:
    """The apartment and this scan's arrangement (a further arrangement is derived from arrangement 1)."""
    r = _rngs(spec)
    apartment = make_apartment(spec.difficulty, r["layout"], spec.scale)
    instances = scan_instances(r["layout"])
    footprints = {i: look.product_design(i).footprint for i in instances}
    arrangement = arrange(apartment, instances, footprints, r["arr1"])
    if spec.arrangement > 1:
        arrangement = arrange(apartment, instances, footprints, r["rearrange"], previous=arrangement)
    return apartment, arrangement, r


def _boxes(ids: np.ndarray, width: int, min_pixels: int) -> np.ndarray:
    """Ground-truth boxes from the visible pixels of each instance: [k, 6] xmin, ymin, xmax, ymax, id, difficulty."""
    rows = []
    for inst in np.unique(ids):
        if inst == 0:
            continue
        ys, xs = np.nonzero(ids == inst)
        if len(ys) < min_pixels:
            continue
        x0, y0, x1, y1 = int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1
        rows.append([x0, y0, x1, y1, int(inst), box_difficulty(x1 - x0, y1 - y0, width)])
    return np.array(rows, dtype=np.int64).reshape(-1, 6)


def _sensor(colour: np.ndarray, depth: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A camera's look: slight blur, exposure jitter and noise; depth in mm with Kinect-like noise and holes."""
    colour = cv2.GaussianBlur(colour, (0, 0), 0.6)
    noise = rng.standard_normal(colour.shape, dtype=np.float32) * np.float32(0.012)
    linear = np.clip((colour * np.float32(rng.uniform(0.92, 1.08)) + noise) * 255, 0, 255).astype(np.uint8)
    rgb = cv2.LUT(linear, GAMMA)
    z = np.where(np.isfinite(depth), depth, 0.0).astype(np.float32)
    mm = z * 1000 + rng.standard_normal(z.shape, dtype=np.float32) * np.float32(1.5) * z * z
    mm[(z <= MIN_DEPTH_M) | (mm > MAX_DEPTH_MM) | (rng.random(z.shape, dtype=np.float32) < 0.01)] = 0
    return rgb, np.clip(mm, 0, 65535).astype(np.uint16)


def generate_scan(spec: ScanSpec, root: str | Path) -> dict:
    """Render and write ``root/<spec.name>`` atomically; return a summary (images, positions, boxes).

    Parameters
    ----------
    spec
        The scan to make.
    root
        The world folder.
    """
    apartment, arrangement, r = layout_scan(spec)
    clearance, bounds = free_floor(apartment, arrangement)
    positions, moves = build_pose_graph(clearance, bounds, spec.spacing, r["positions"])
    mesh, lights = build_scene(apartment, arrangement, r["look"], r["lights"])
    renderer = Renderer(mesh, lights)
    n = len(positions) * HEADINGS
    names = [image_name(0, spec.home, spec.arrangement, i + 1) + ".jpg" for i in range(n)]
    headings = np.tile(np.arange(HEADINGS), len(positions)) * (2 * np.pi / HEADINGS)
    centres = np.repeat(positions, HEADINGS, axis=0)
    world_pos = np.stack([centres[:, 0], np.full(n, CAMERA_HEIGHT), centres[:, 1]], 1)
    directions = np.stack([np.cos(headings), np.zeros(n), np.sin(headings)], 1)
    boxes = []
    present: set[int] = set()
    with atomic_path(Path(root) / spec.name) as tmp:
        (tmp / "jpg_rgb").mkdir(parents=True)
        (tmp / "high_res_depth").mkdir()
        cam = None
        for i in range(n):
            cam = Camera.horizontal(spec.width, spec.height, HFOV, world_pos[i], headings[i])
            zbuf, fbuf = renderer.rasterise(cam)
            colour = renderer.shade(cam, zbuf, fbuf)
            rgb, depth_mm = _sensor(colour, zbuf, r["noise"])
            ids = np.where(fbuf >= 0, mesh.instance[np.maximum(fbuf, 0)], 0)
            b = _boxes(ids, spec.width, spec.min_pixels)
            boxes.append(b)
            present.update(int(v) for v in b[:, 4])
            cv2.imwrite(str(tmp / "jpg_rgb" / names[i]), rgb[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 90])
            cv2.imwrite(str(tmp / "high_res_depth" / (names[i][:13] + "03.png")), depth_mm)
        placed = sorted({p.instance for p in arrangement.objects})
        write_scan_metadata(
            tmp,
            image_names=names,
            moves=moves,
            boxes=boxes,
            world_pos_mm=world_pos * 1000,
            directions=directions,
            intrinsics=tuple(cam.intrinsics),
            present_names=[INSTANCE_NAMES[i - 1] for i in placed if i in present],
        )
        layout = {"apartment": asdict(apartment), "arrangement": asdict(arrangement), "spec": asdict(spec)}
        (tmp / "synthetic_layout.json").write_text(json.dumps(layout))
    return {
        "scan": spec.name,
        "images": n,
        "positions": len(positions),
        "boxes": int(sum(len(b) for b in boxes)),
    }
