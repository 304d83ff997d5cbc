"""Product images, the BigBIRD stand-in: each instance alone on a plain background, from several angles and lights.

They are clean close-ups under studio light, unlike the small, noisy, room-lit views in the scans, so a
classifier trained on them faces the same domain gap as the paper's.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from avos.dataset.instances import INSTANCE_NAMES
from avos.fileio import atomic_path
from avos.synthetic import appearance as look
from avos.synthetic.render import Camera, Lights, MeshBuilder, Renderer
from avos.synthetic.scene import add_product

AZIMUTHS = 8
ELEVATIONS = (0.0, 25.0, 45.0)
SIZE = 160


def product_images(
    instance_id: int, size: int = SIZE, azimuths: int = AZIMUTHS, elevations: tuple[float, ...] = ELEVATIONS
) -> list[np.ndarray]:
    """Renders of one instance: ``azimuths`` × ``elevations`` views, alternating two studio lights (RGB uint8)."""
    b = MeshBuilder(texture_size=look.S)
    textures: dict[int, tuple[int, int]] = {}

    def product_textures(inst: int) -> tuple[int, int]:
        if inst not in textures:
            design = look.product_design(inst)
            textures[inst] = (
                b.add_texture(look.label_texture(design)),
                b.add_texture(look.cap_texture(design)),
            )
        return textures[inst]

    add_product(b, product_textures, instance_id, 0.0, 0.0, 0.0, 0.0)
    mesh = b.build()
    top = mesh.corners[..., 1].max()
    extent = float(np.ptp(mesh.corners.reshape(-1, 3), axis=0).max())
    centre = np.array([0.0, top / 2, 0.0])
    rng = np.random.default_rng(instance_id)
    images = []
    for e_i, elevation in enumerate(elevations):
        for a in range(azimuths):
            az = 2 * np.pi * a / azimuths + np.pi / 2
            heading, pitch = az + np.pi, -np.radians(elevation)
            forward = np.array([np.cos(heading) * np.cos(pitch), np.sin(pitch), np.sin(heading) * np.cos(pitch)])
            dist = extent / (2 * np.tan(np.radians(15)) * 0.75)
            cam = Camera.horizontal(size, size, 30.0, centre - forward * dist, heading, pitch)
            key = 1 if (a + e_i) % 2 else -1
            lights = Lights(
                ambient=np.full(3, 0.55),
                positions=np.array([cam.c + np.array([key * dist, dist, 0.0]), cam.c + np.array([0, 0.2, 0])]),
                colours=np.array([[0.55, 0.55, 0.55], [0.25, 0.25, 0.25]]),
                falloff=10.0,
            )
            renderer = Renderer(mesh, lights)
            zbuf, fbuf = renderer.rasterise(cam)
            background = np.full(3, rng.uniform(0.88, 0.97), np.float32)
            colour = renderer.shade(cam, zbuf, fbuf, background=background)
            images.append(np.clip(colour * 255, 0, 255).astype(np.uint8))
    return images


def write_products(
    root: str | Path, size: int = SIZE, azimuths: int = AZIMUTHS, elevations: tuple[float, ...] = ELEVATIONS
) -> None:
    """Write ``root/products/<name>/NNN.png`` for every instance (each folder atomically; existing ones kept)."""
    for i, name in enumerate(INSTANCE_NAMES, start=1):
        folder = Path(root) / "products" / name
        if folder.is_dir():
            continue
        with atomic_path(folder) as tmp:
            tmp.mkdir()
            for k, img in enumerate(product_images(i, size, azimuths, elevations)):
                cv2.imwrite(str(tmp / f"{k:03d}.png"), img[..., ::-1])
