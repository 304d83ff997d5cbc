"""How things look: procedural material textures and the 33 product designs.

Product designs depend only on the instance id (never on the world seed), so an instance looks the same in every
scan and in its product images, as a real product does. Look-alike groups share one design and differ in one accent
colour, so their members look alike, as in AVD.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from avos.dataset.instances import INSTANCE_NAMES, LOOKALIKE_GROUPS

S = 128  # texture size


def _noise(rng: np.random.Generator, scale: int, amount: float) -> np.ndarray:
    """Tileable noise of feature size ~``scale`` texels (filtered in the Fourier domain, so it wraps seamlessly)."""
    freq = np.fft.fftfreq(S)
    radius2 = freq[:, None] ** 2 + freq[None, :] ** 2
    spectrum = np.fft.fft2(rng.standard_normal((S, S))) * np.exp(-radius2 * (np.pi * scale) ** 2 / 2)
    field = np.fft.ifft2(spectrum).real
    return (field / (field.std() + 1e-9)).astype(np.float32)[..., None] * amount


def _finish(img: np.ndarray) -> np.ndarray:
    return np.clip(img * 255, 0, 255).astype(np.uint8)


def solid(colour, rng: np.random.Generator, grain: float = 0.04) -> np.ndarray:
    """A flat colour with a little fine noise (paint, plastic)."""
    return _finish(np.asarray(colour, np.float32) * (1 + _noise(rng, 4, grain) + _noise(rng, 32, grain)))


def wood(rng: np.random.Generator, planks: bool = False) -> np.ndarray:
    """Wood grain; with ``planks``, seams between floor boards."""
    base = np.array([0.55, 0.36, 0.2]) * rng.uniform(0.6, 1.25) + rng.uniform(-0.05, 0.05, 3)
    y = np.linspace(0, 1, S)[:, None]
    x = np.linspace(0, 1, S)[None, :]
    warp = _noise(rng, 16, 1.0)[..., 0]
    grain = 0.5 + 0.5 * np.sin((y * 40 + warp * 3) * 2 * np.pi * rng.uniform(0.5, 1.5))
    img = base * (0.82 + 0.18 * grain[..., None])
    if planks:
        seam = (np.abs((x * 4) % 1 - 0.5) > 0.48) | (np.abs((y * 1) % 1 - 0.5) > 0.49)
        img = img * np.where(seam[..., None], 0.6, 1.0)
    return _finish(img)


def fabric(rng: np.random.Generator, colour=None) -> np.ndarray:
    """A woven fabric of a random or given colour."""
    colour = rng.uniform(0.15, 0.8, 3) if colour is None else np.asarray(colour)
    i = np.arange(S)
    weave = ((i[:, None] // 2 + i[None, :] // 2) % 2)[..., None] * 0.08
    return _finish(colour * (0.9 + weave + _noise(rng, 2, 0.05)))


def tiles(rng: np.random.Generator) -> np.ndarray:
    """Floor tiles with grout lines."""
    colour = rng.uniform(0.55, 0.9) * np.array([1.0, 0.97, 0.92]) * rng.uniform(0.85, 1.0, 3)
    i = np.arange(S)
    grout = ((i % (S // 2)) < 3)[:, None] | ((i % (S // 2)) < 3)[None, :]
    return _finish(np.where(grout[..., None], colour * 0.55, colour * (1 + _noise(rng, 8, 0.05))))


def picture(rng: np.random.Generator) -> np.ndarray:
    """An abstract painting in a dark frame."""
    img = np.ones((S, S, 3), np.float32) * rng.uniform(0.2, 0.9, 3)
    for _ in range(int(rng.integers(3, 8))):
        c = rng.uniform(0, 1, 3)
        centre = tuple(int(v) for v in rng.integers(0, S, 2))
        axes = tuple(int(v) for v in rng.integers(8, S // 2, 2))
        cv2.ellipse(img, centre, axes, float(rng.uniform(0, 180)), 0, 360, c.tolist(), -1)
    img = cv2.GaussianBlur(img, (0, 0), 2)
    frame = 8
    img[:frame], img[-frame:], img[:, :frame], img[:, -frame:] = 0.12, 0.12, 0.12, 0.12
    return _finish(img)


def book_spines(rng: np.random.Generator) -> np.ndarray:
    """A row of book spines."""
    img = np.zeros((S, S, 3), np.float32)
    x = 0
    while x < S:
        w = int(rng.integers(6, 18))
        img[:, x : x + w] = rng.uniform(0.1, 0.85, 3)
        img[S // 5 : S // 5 + 3, x : x + w] *= 0.5
        x += w
    return _finish(img * (1 + _noise(rng, 4, 0.04)))


@dataclass(frozen=True)
class ProductDesign:
    """One instance's shape and label: ``shape`` is box | bottle | can | flat | cup."""

    shape: str
    size: tuple[float, float, float]  # box: (width, height, depth); round: (radius, height, top radius)
    base: tuple[float, float, float]
    second: tuple[float, float, float]
    accent: tuple[float, float, float]
    cap: tuple[float, float, float]
    seed: int

    @property
    def footprint(self) -> float:
        """Radius of the floor-plane footprint, for spacing things out."""
        if self.shape == "box":
            return 0.5 * float(np.hypot(self.size[0], self.size[2]))
        return float(max(self.size[0], self.size[2]))


# id → (shape, size in metres, base colour, second colour, cap colour). Colours loosely follow the real products.
_PRODUCTS = {
    1: ("box", (0.09, 0.12, 0.04), (0.1, 0.15, 0.5), (0.95, 0.8, 0.1), (0.1, 0.15, 0.5)),
    2: ("bottle", (0.045, 0.22, 0.02), (0.45, 0.2, 0.05), (0.85, 0.15, 0.1), (0.9, 0.9, 0.85)),
    3: ("can", (0.043, 0.045, 0.043), (0.1, 0.3, 0.7), (0.95, 0.85, 0.2), (0.75, 0.75, 0.75)),
    4: ("bottle", (0.025, 0.15, 0.012), (0.95, 0.85, 0.6), (0.6, 0.25, 0.05), (0.1, 0.1, 0.1)),
    5: ("bottle", (0.03, 0.2, 0.013), (0.2, 0.08, 0.04), (0.85, 0.05, 0.1), (0.85, 0.05, 0.1)),
    6: ("box", (0.2, 0.05, 0.045), (0.95, 0.95, 0.95), (0.1, 0.35, 0.8), (0.95, 0.95, 0.95)),
    7: ("bottle", (0.022, 0.16, 0.01), (0.8, 0.1, 0.05), (0.95, 0.95, 0.9), (0.9, 0.9, 0.9)),
    8: ("bottle", (0.011, 0.135, 0.009), (0.95, 0.95, 0.95), (0.85, 0.05, 0.05), (0.85, 0.05, 0.05)),
    9: ("box", (0.17, 0.014, 0.075), (0.3, 0.15, 0.08), (0.8, 0.8, 0.8), (0.3, 0.15, 0.08)),
    10: ("box", (0.19, 0.28, 0.065), (0.95, 0.7, 0.15), (0.2, 0.45, 0.85), (0.95, 0.7, 0.15)),
    12: ("can", (0.04, 0.1, 0.04), (0.8, 0.1, 0.08), (0.95, 0.95, 0.9), (0.75, 0.75, 0.75)),
    13: ("bottle", (0.042, 0.21, 0.018), (0.2, 0.65, 0.3), (0.95, 0.95, 0.95), (0.95, 0.95, 0.95)),
    14: ("box", (0.15, 0.22, 0.06), (0.95, 0.95, 0.92), (0.8, 0.15, 0.1), (0.95, 0.95, 0.92)),
    15: ("box", (0.19, 0.13, 0.05), (0.25, 0.5, 0.2), (0.95, 0.9, 0.75), (0.25, 0.5, 0.2)),
    16: ("box", (0.2, 0.13, 0.05), (0.35, 0.25, 0.65), (0.95, 0.75, 0.3), (0.35, 0.25, 0.65)),
    17: ("bottle", (0.035, 0.17, 0.015), (0.95, 0.55, 0.7), (0.2, 0.3, 0.6), (0.3, 0.4, 0.7)),
    18: ("can", (0.038, 0.23, 0.038), (0.45, 0.15, 0.1), (0.95, 0.6, 0.1), (0.75, 0.1, 0.1)),
    19: ("can", (0.042, 0.11, 0.042), (0.95, 0.95, 0.95), (0.1, 0.2, 0.55), (0.7, 0.7, 0.7)),
    20: ("box", (0.19, 0.12, 0.05), (0.45, 0.25, 0.15), (0.85, 0.15, 0.1), (0.45, 0.25, 0.15)),
    21: ("can", (0.027, 0.135, 0.027), (0.15, 0.2, 0.55), (0.8, 0.8, 0.85), (0.75, 0.75, 0.75)),
    22: ("bottle", (0.04, 0.18, 0.015), (0.75, 0.85, 0.9), (0.2, 0.4, 0.7), (0.95, 0.95, 0.95)),
    25: ("box", (0.2, 0.13, 0.05), (0.95, 0.85, 0.1), (0.2, 0.5, 0.9), (0.95, 0.85, 0.1)),
    26: ("bottle", (0.028, 0.18, 0.013), (0.9, 0.85, 0.7), (0.75, 0.1, 0.1), (0.75, 0.1, 0.1)),
    27: ("bottle", (0.04, 0.22, 0.025), (0.55, 0.75, 0.25), (0.95, 0.95, 0.9), (0.3, 0.5, 0.15)),
    28: ("box", (0.19, 0.14, 0.05), (0.15, 0.4, 0.15), (0.9, 0.8, 0.45), (0.15, 0.4, 0.15)),
    32: ("flat", (0.11, 0.015, 0.11), (0.97, 0.97, 0.95), (0.9, 0.9, 0.88), (0.97, 0.97, 0.95)),
    33: ("cup", (0.03, 0.12, 0.045), (0.85, 0.08, 0.1), (0.95, 0.95, 0.95), (0.85, 0.08, 0.1)),
}
# Members of a look-alike group take the design of the group's first member and differ in the accent colour.
_GROUP_ACCENTS = {
    22: (0.75, 0.85, 0.9), 23: (0.9, 0.7, 0.3), 24: (0.97, 0.97, 0.95),  # softsoap clear, gold, white
    15: (0.25, 0.15, 0.1), 28: (0.85, 0.6, 0.35), 29: (0.8, 0.65, 0.3), 30: (0.7, 0.5, 0.25), 31: (0.6, 0.35, 0.2),
    10: (0.2, 0.45, 0.85), 11: (0.55, 0.3, 0.15),  # honey roasted, with almonds
}  # fmt: skip


def product_design(instance_id: int) -> ProductDesign:
    """The fixed design of an AVD instance (1..33)."""
    base_id = instance_id
    for group in LOOKALIKE_GROUPS:
        if instance_id in group:
            base_id = min(group) if min(group) in _PRODUCTS else min(g for g in group if g in _PRODUCTS)
    shape, size, base, second, cap = _PRODUCTS[base_id]
    if instance_id in (22, 23, 24):  # soap: the liquid colour is the bottle's colour
        base = _GROUP_ACCENTS[instance_id]
    accent = _GROUP_ACCENTS.get(instance_id, tuple(np.clip(np.array(second) * 0.6 + 0.3, 0, 1)))
    return ProductDesign(shape, size, base, second, accent, cap, seed=1000 + base_id)


def label_texture(design: ProductDesign) -> np.ndarray:
    """The printed label: bands, a logo and lines of 'text', from the design's own seed."""
    rng = np.random.default_rng(design.seed)
    img = np.ones((S, S, 3), np.float32) * np.array(design.base, np.float32)
    band_top = int(rng.integers(S // 5, S // 2))
    band_h = int(rng.integers(S // 8, S // 4))
    img[band_top : band_top + band_h] = design.second
    # the accent stripe is what tells look-alike group members apart
    img[band_top + band_h : band_top + band_h + S // 12] = design.accent
    logo_c = (int(rng.integers(S // 4, 3 * S // 4)), int(rng.integers(S // 8, band_top + band_h // 2)))
    cv2.ellipse(img, logo_c, (int(S * 0.22), int(S * 0.1)), 0, 0, 360, tuple(float(c) for c in design.second), -1)
    cv2.ellipse(img, logo_c, (int(S * 0.22), int(S * 0.1)), 0, 0, 360, (0.98, 0.98, 0.98), 2)
    ink = (0.05, 0.05, 0.05) if np.mean(design.base) > 0.5 else (0.95, 0.95, 0.95)
    for row in range(band_top + band_h + S // 8, S - 6, 9):
        x = int(rng.integers(6, 20))
        while x < S - 10:
            w = int(rng.integers(3, 10))
            cv2.rectangle(img, (x, row), (x + w, row + 4), ink, -1)
            x += w + int(rng.integers(2, 6))
    label = _finish(img)
    # the brand in the band, in real letters
    brand = INSTANCE_NAMES[design.seed - 1001].split("_")[0].upper()[:7]
    cv2.putText(label, brand, (6, band_top + band_h - 5), cv2.FONT_HERSHEY_SIMPLEX, band_h / 34,
                (250, 250, 250), 2, cv2.LINE_AA)  # fmt: skip
    return label


def cap_texture(design: ProductDesign) -> np.ndarray:
    """The top of a product: its cap colour."""
    return solid(design.cap, np.random.default_rng(design.seed + 1), 0.02)
