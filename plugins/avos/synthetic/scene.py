"""From a layout to something to render: the textured mesh, the lights and the free-floor grid."""

from __future__ import annotations

import cv2
import numpy as np
from avos.synthetic import appearance as look
from avos.synthetic.layout import WALL_HEIGHT, WALL_THICKNESS, Apartment, Arrangement, Furniture, Rect
from avos.synthetic.render import Lights, Mesh, MeshBuilder
from avos.synthetic.shapes import add_box, add_prism

UP = np.array([0.0, 1.0, 0.0])


def _floor_quad(b: MeshBuilder, rect: Rect, y: float, tex: int, repeat: float, down: bool = False) -> None:
    x0, z0, x1, z1 = rect.x0, rect.z0, rect.x1, rect.z1
    corners = np.array([[x0, y, z0], [x1, y, z0], [x1, y, z1], [x0, y, z1]])
    b.add_quad(corners, -UP if down else UP, tex, corners[0], [repeat, 0, 0], [0, 0, repeat])


class _Materials:
    """The scan's palette: textures registered once, picked by style number."""

    def __init__(self, b: MeshBuilder, rng: np.random.Generator):
        self.rng = rng
        self.b = b
        t = b.add_texture
        self.woods = [t(look.wood(rng)) for _ in range(4)]
        self.fabrics = [t(look.fabric(rng)) for _ in range(4)]
        self.paints = [t(look.solid(rng.uniform(0.55, 0.95, 3), rng, 0.025)) for _ in range(4)]
        self.floors = [
            t(look.wood(rng, planks=True)),
            t(look.tiles(rng)),
            t(look.fabric(rng, rng.uniform(0.3, 0.6, 3))),
        ]
        self.stone = t(look.solid(rng.uniform(0.25, 0.75) * np.ones(3), rng, 0.12))
        self.white = t(look.solid((0.93, 0.93, 0.9), rng, 0.02))
        self.dark = t(look.solid((0.12, 0.12, 0.13), rng, 0.03))
        self.cardboard = t(look.solid((0.65, 0.5, 0.32), rng, 0.08))
        self.books = [t(look.book_spines(rng)) for _ in range(3)]
        self.pictures = [t(look.picture(rng)) for _ in range(8)]
        self.clutter_colours = [t(look.solid(rng.uniform(0.1, 0.9, 3), rng)) for _ in range(8)]
        self.green = t(look.solid((0.2, 0.45, 0.15), rng, 0.15))
        self.products: dict[int, tuple[int, int]] = {}

    def product(self, instance: int) -> tuple[int, int]:
        if instance not in self.products:
            design = look.product_design(instance)
            self.products[instance] = (self.b.add_texture(look.label_texture(design)),
                                       self.b.add_texture(look.cap_texture(design)))  # fmt: skip
        return self.products[instance]


def add_product(b: MeshBuilder, mats_product, instance: int, x: float, z: float, bottom: float, yaw: float) -> None:
    """Add one product instance, standing at (x, bottom, z)."""
    design = look.product_design(instance)
    label, cap = mats_product(instance)
    s = design.size
    if design.shape == "box":
        add_box(b, (x, z), bottom, s, {"front": label, "back": label, "side": cap}, yaw, None, instance)
    elif design.shape == "bottle":  # body, shoulder and neck
        r, h, rt = s
        add_prism(b, (x, z), bottom, r, 0.62 * h, label, cap, yaw=yaw, instance=instance)
        add_prism(b, (x, z), bottom + 0.62 * h, r, 0.18 * h, cap, cap, top_radius=rt, yaw=yaw, instance=instance)
        add_prism(b, (x, z), bottom + 0.8 * h, rt, 0.2 * h, cap, cap, sides=6, yaw=yaw, instance=instance)
    elif design.shape == "cup":
        add_prism(b, (x, z), bottom, s[0], s[1], label, cap, top_radius=s[2], yaw=yaw, instance=instance)
    else:  # can, flat
        add_prism(b, (x, z), bottom, s[0], s[1], label, cap, yaw=yaw, instance=instance)


def _add_furniture(b: MeshBuilder, f: Furniture, m: _Materials) -> None:
    r = f.rect
    cx, cz = r.centre
    wood, fabric, paint = m.woods[f.style], m.fabrics[f.style], m.paints[f.style]
    along_x = f.facing in ("+z", "-z")
    length, depth = (r.w, r.d) if along_x else (r.d, r.w)
    yaw = 0.0 if along_x else np.pi / 2
    back = {"+z": (0, -1), "-z": (0, 1), "+x": (-1, 0), "-x": (1, 0)}[f.facing]  # towards the wall

    def offset(d: float) -> tuple[float, float]:
        return cx + back[0] * d, cz + back[1] * d

    if f.kind in ("table", "coffee_table", "desk"):
        add_box(b, (cx, cz), f.height - 0.04, (r.w, 0.04, r.d), wood)
        for sx in (-1, 1):
            for sz in (-1, 1):
                add_box(
                    b,
                    (cx + sx * (r.w / 2 - 0.05), cz + sz * (r.d / 2 - 0.05)),
                    0,
                    (0.05, f.height - 0.04, 0.05),
                    wood,
                )
    elif f.kind == "counter":
        add_box(b, (cx, cz), 0, (length, f.height - 0.04, depth), paint, yaw)
        add_box(b, (cx, cz), f.height - 0.04, (length + 0.02, 0.04, depth + 0.02), m.stone, yaw)
    elif f.kind == "shelf":
        add_box(b, offset(depth / 2 - 0.01), 0, (length, f.height, 0.02), wood, yaw)
        for side in (-1, 1):
            sx, sz = (side * (length / 2 - 0.01), 0) if along_x else (0, side * (length / 2 - 0.01))
            add_box(b, (cx + sx, cz + sz), 0, (0.02, f.height, depth), wood, yaw)
        for s in f.surfaces:
            add_box(b, (cx, cz), s.height - 0.02, (length, 0.02, depth), wood, yaw)
        add_box(b, (cx, cz), 0, (length, 0.05, depth), wood, yaw)
    elif f.kind == "sofa":
        add_box(b, (cx, cz), 0, (length, 0.45, depth), fabric, yaw)
        add_box(b, offset(depth / 2 - 0.1), 0.45, (length, 0.4, 0.2), fabric, yaw)
    elif f.kind == "bed":
        add_box(b, (cx, cz), 0, (r.w, 0.35, r.d), wood)
        add_box(b, (cx, cz), 0.35, (r.w - 0.04, 0.2, r.d - 0.04), fabric)
        add_box(b, offset((r.d if along_x else r.w) / 2 - 0.03), 0, (length if not along_x else r.w, 1.0, 0.06), wood,
                0.0 if along_x else np.pi / 2)  # fmt: skip
    else:  # cabinet, tv_stand, nightstand, wardrobe: a closed box
        add_box(b, (cx, cz), 0, (length, f.height, depth), paint if f.kind == "wardrobe" else wood, yaw)


def _add_clutter(b: MeshBuilder, p, m: _Materials) -> None:
    colour = m.clutter_colours[p.style]
    if p.clutter == "books":
        add_box(
            b,
            (p.x, p.z),
            p.bottom,
            (0.22, 0.22, 0.16),
            {"front": m.books[p.style % 3], "side": colour},
            p.yaw,
            None,
        )
    elif p.clutter == "vase":
        add_prism(b, (p.x, p.z), p.bottom, 0.05, 0.25, colour, colour, top_radius=0.035)
    elif p.clutter == "carton":
        add_box(b, (p.x, p.z), p.bottom, (0.3, 0.22, 0.25), m.cardboard, p.yaw, None)
    elif p.clutter == "plant":
        add_prism(b, (p.x, p.z), p.bottom, 0.07, 0.16, colour, m.dark)
        add_prism(b, (p.x, p.z), p.bottom + 0.16, 0.12, 0.3, m.green, m.green, sides=7, top_radius=0.05)
    elif p.clutter == "lamp":
        add_prism(b, (p.x, p.z), p.bottom, 0.015, 0.3, m.dark, m.dark, sides=6)
        add_prism(b, (p.x, p.z), p.bottom + 0.3, 0.11, 0.16, m.white, m.white, top_radius=0.07)
    elif p.clutter == "mug":
        add_prism(b, (p.x, p.z), p.bottom, 0.04, 0.1, colour, m.dark)
    else:  # tin
        add_prism(b, (p.x, p.z), p.bottom, 0.05, 0.08, colour, colour)


def build_scene(
    apartment: Apartment, arrangement: Arrangement, rng: np.random.Generator, light_rng: np.random.Generator
) -> tuple[Mesh, Lights]:
    """The textured mesh (materials from ``rng``: the apartment's) and the lights (from ``light_rng``: the scan's)."""
    b = MeshBuilder(texture_size=look.S)
    m = _Materials(b, rng)
    for room in apartment.rooms:
        _floor_quad(b, room, 0.0, m.floors[int(rng.integers(len(m.floors)))], 0.8)
    for door in apartment.doors:
        _floor_quad(b, door.grow(0.0), 0.0, m.floors[0], 0.8)
    _floor_quad(b, apartment.bounds, WALL_HEIGHT, m.white, 1.0, down=True)
    wall_tex = m.paints[int(rng.integers(4))]
    for w in apartment.walls:
        fp = w.footprint()
        add_box(
            b,
            fp.centre,
            0.0,
            (fp.w, WALL_HEIGHT, fp.d),
            wall_tex,
            repeat=1.2,
            faces=("front", "back", "left", "right"),
        )
    centre = np.array(apartment.bounds.centre)
    for wall, along, height, style in arrangement.pictures:
        a = np.array([wall.x0, wall.z0])
        direction = np.array([wall.x1, wall.z1]) - a
        direction /= np.linalg.norm(direction)
        normal = np.array([-direction[1], direction[0]])
        pos = a + direction * along
        if normal @ (centre - pos) < 0:
            normal = -normal
        pos = pos + normal * (WALL_THICKNESS / 2 + 0.01)
        add_box(b, pos, height - 0.3, (0.02, 0.6, 0.8) if abs(normal[0]) > 0.5 else (0.8, 0.6, 0.02),
                m.pictures[style], repeat=None)  # fmt: skip
    for rug, style in arrangement.rugs:
        _floor_quad(b, rug, 0.005, m.fabrics[style % 4], 0.3)
    for f in arrangement.furniture:
        _add_furniture(b, f, m)
    for p in arrangement.clutter:
        _add_clutter(b, p, m)
    for p in arrangement.objects:
        add_product(b, m.product, p.instance, p.x, p.z, p.bottom, p.yaw)
    tint = np.array([1.0, light_rng.uniform(0.9, 1.0), light_rng.uniform(0.75, 0.95)])
    lamps = np.array([[*r.centre, 0.0] for r in apartment.rooms])[:, [0, 2, 1]]
    lamps[:, 1] = WALL_HEIGHT - 0.1
    lights = Lights(
        ambient=tint * light_rng.uniform(0.35, 0.55),
        positions=lamps,
        colours=np.tile(tint * light_rng.uniform(0.6, 0.9), (len(lamps), 1)),
    )
    return b.build(), lights


GRID = 0.05  # metres per free-floor cell


def free_floor(apartment: Apartment, arrangement: Arrangement) -> tuple[np.ndarray, Rect]:
    """Distance (metres) from each floor cell to the nearest wall or furniture, 0 outside the apartment."""
    bounds = apartment.bounds
    h = int(np.ceil(bounds.d / GRID))
    w = int(np.ceil(bounds.w / GRID))
    free = np.ones((h, w), np.uint8)

    def block(r: Rect) -> None:
        x0, x1 = int(np.floor((r.x0 - bounds.x0) / GRID)), int(np.ceil((r.x1 - bounds.x0) / GRID))
        z0, z1 = int(np.floor((r.z0 - bounds.z0) / GRID)), int(np.ceil((r.z1 - bounds.z0) / GRID))
        free[max(z0, 0) : max(z1, 0), max(x0, 0) : max(x1, 0)] = 0

    for wall in apartment.walls:
        block(wall.footprint())
    for f in arrangement.furniture:
        block(f.rect)
    for p in arrangement.objects + arrangement.clutter:
        if p.bottom == 0.0:
            block(Rect(p.x - 0.1, p.z - 0.1, p.x + 0.1, p.z + 0.1))
    free[0, :] = free[-1, :] = free[:, 0] = free[:, -1] = 0
    return cv2.distanceTransform(free, cv2.DIST_L2, 5) * GRID, bounds
