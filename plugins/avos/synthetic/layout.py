"""Apartment layouts: rooms, walls with doors, furniture with surfaces, target objects and clutter.

A layout is plain data (rectangles and placements) so that it can be meshed for rendering, rasterised into a
free-space grid for robot positions, and drawn as a top-down map. Everything is axis-aligned in the floor plane
(x, z), except objects and clutter, which stand at any yaw.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

WALL_HEIGHT = 2.5
WALL_THICKNESS = 0.1
DOOR_WIDTH = (1.0, 1.3)


@dataclass
class Rect:
    """An axis-aligned rectangle in the floor plane."""

    x0: float
    z0: float
    x1: float
    z1: float

    @property
    def w(self) -> float:
        return self.x1 - self.x0

    @property
    def d(self) -> float:
        return self.z1 - self.z0

    @property
    def area(self) -> float:
        return self.w * self.d

    @property
    def centre(self) -> tuple[float, float]:
        return ((self.x0 + self.x1) / 2, (self.z0 + self.z1) / 2)

    def grow(self, m: float) -> Rect:
        return Rect(self.x0 - m, self.z0 - m, self.x1 + m, self.z1 + m)

    def overlaps(self, o: Rect) -> bool:
        return self.x0 < o.x1 and o.x0 < self.x1 and self.z0 < o.z1 and o.z0 < self.z1

    def inside(self, o: Rect) -> bool:
        return self.x0 >= o.x0 and self.x1 <= o.x1 and self.z0 >= o.z0 and self.z1 <= o.z1


@dataclass
class Wall:
    """A straight wall segment (axis-aligned) of the standard thickness, from (x0, z0) to (x1, z1)."""

    x0: float
    z0: float
    x1: float
    z1: float

    def footprint(self) -> Rect:
        t = WALL_THICKNESS / 2
        return Rect(
            min(self.x0, self.x1) - t,
            min(self.z0, self.z1) - t,
            max(self.x0, self.x1) + t,
            max(self.z0, self.z1) + t,
        )


@dataclass
class Surface:
    """A horizontal surface objects can stand on."""

    rect: Rect
    height: float


@dataclass
class Furniture:
    """A piece of furniture: ``kind`` picks its shape; ``rect`` is its footprint; ``facing`` the free side."""

    kind: str
    rect: Rect
    height: float
    facing: str  # "+x" | "-x" | "+z" | "-z": the side a person uses
    style: int  # picks materials
    movable: bool = True
    surfaces: list[Surface] = field(default_factory=list)


@dataclass
class Placement:
    """A small thing standing on a surface: a target instance (``instance`` > 0) or clutter (``clutter`` kind)."""

    x: float
    z: float
    bottom: float
    yaw: float
    instance: int = 0
    clutter: str = ""
    style: int = 0


@dataclass
class Apartment:
    """Rooms and walls: what stays between arrangements."""

    difficulty: str
    rooms: list[Rect]
    walls: list[Wall]
    doors: list[Rect]  # door openings (footprint of the gap), kept clear of furniture
    bounds: Rect


@dataclass
class Arrangement:
    """Furniture and the things on it: what changes between arrangements."""

    furniture: list[Furniture]
    objects: list[Placement]
    clutter: list[Placement]
    pictures: list[tuple[Wall, float, float, int]]  # wall, position along it, height, style
    rugs: list[tuple[Rect, int]]


# Apartment shapes per difficulty: (rooms, width range, depth range, door width range), metres.
SHAPES = {
    "simple": (1, (3.2, 4.2), (3.4, 4.6), DOOR_WIDTH),
    "medium": (1, (4.6, 6.0), (4.6, 6.0), DOOR_WIDTH),
    "hard": (3, (7.5, 9.5), (5.5, 7.5), (1.2, 1.8)),
}


def _split(
    rect: Rect,
    n: int,
    rng: np.random.Generator,
    walls: list[Wall],
    doors: list[Rect],
    rooms: list[Rect],
    door_width: tuple[float, float] = DOOR_WIDTH,
):
    """Binary space partition of ``rect`` into ``n`` rooms; each split wall gets one door."""
    if n == 1:
        rooms.append(rect)
        return
    along_x = rect.w >= rect.d
    length = rect.w if along_x else rect.d
    frac = rng.uniform(0.38, 0.62)
    cut = (rect.x0 if along_x else rect.z0) + frac * length
    n_left = n // 2
    if along_x:
        a, b = Rect(rect.x0, rect.z0, cut, rect.z1), Rect(cut, rect.z0, rect.x1, rect.z1)
        span = (rect.z0, rect.z1)
    else:
        a, b = Rect(rect.x0, rect.z0, rect.x1, cut), Rect(rect.x0, cut, rect.x1, rect.z1)
        span = (rect.x0, rect.x1)
    width = min(rng.uniform(*door_width), span[1] - span[0] - 1.2)
    lo = rng.uniform(span[0] + 0.5, span[1] - 0.5 - width)
    hi = lo + width
    t = WALL_THICKNESS
    if along_x:
        walls += [Wall(cut, span[0], cut, lo), Wall(cut, hi, cut, span[1])]
        doors.append(Rect(cut - t, lo, cut + t, hi))
    else:
        walls += [Wall(span[0], cut, lo, cut), Wall(hi, cut, span[1], cut)]
        doors.append(Rect(lo, cut - t, hi, cut + t))
    _split(a, n_left, rng, walls, doors, rooms, door_width)
    _split(b, n - n_left, rng, walls, doors, rooms, door_width)


def make_apartment(difficulty: str, rng: np.random.Generator, scale: float = 1.0) -> Apartment:
    """A new apartment of ``difficulty`` simple | medium | hard (``scale`` shrinks it, for tiny worlds)."""
    n, wr, dr, door_width = SHAPES[difficulty]
    w, d = rng.uniform(*wr) * scale, rng.uniform(*dr) * scale
    if difficulty == "medium" and rng.random() < 0.4:
        n, w = 2, w + rng.uniform(2.4, 3.0) * scale  # a small extra room beside the large one
    if difficulty == "hard" and rng.random() < 0.25:
        n, w = 4, w * 1.12
    bounds = Rect(0.0, 0.0, w, d)
    walls = [Wall(0, 0, w, 0), Wall(w, 0, w, d), Wall(w, d, 0, d), Wall(0, d, 0, 0)]
    doors: list[Rect] = []
    rooms: list[Rect] = []
    _split(bounds, n, rng, walls, doors, rooms, door_width)
    return Apartment(difficulty, rooms, walls, doors, bounds)


# Furniture catalogue: kind → (width range along the wall, depth, height, surface heights).
CATALOGUE = {
    "counter": ((1.2, 2.4), 0.6, 0.9, (0.9,)),
    "shelf": ((0.8, 1.4), 0.35, 1.8, (0.45, 0.85, 1.25, 1.65)),
    "sofa": ((1.6, 2.2), 0.85, 0.8, ()),
    "bed": ((1.4, 1.8), 2.0, 0.55, ()),
    "cabinet": ((0.8, 1.2), 0.5, 1.0, (1.0,)),
    "tv_stand": ((1.0, 1.6), 0.45, 0.5, (0.5,)),
    "desk": ((1.0, 1.4), 0.6, 0.75, (0.75,)),
    "nightstand": ((0.4, 0.5), 0.4, 0.55, (0.55,)),
    "wardrobe": ((0.9, 1.4), 0.6, 2.0, ()),
}
SURFACE_KINDS = ("counter", "shelf", "cabinet", "desk", "tv_stand", "nightstand")
CENTRE_PIECES = {"table": ((0.9, 1.6), (0.7, 1.0), 0.75), "coffee_table": ((0.8, 1.2), (0.5, 0.7), 0.42)}
SURFACE_MARGIN = 0.06


def _occupied(rect: Rect, taken: list[Rect]) -> bool:
    return any(rect.overlaps(t) for t in taken)


def _against_wall(kind: str, room: Rect, rng: np.random.Generator, taken: list[Rect], style: int) -> Furniture | None:
    wr, depth, height, tops = CATALOGUE[kind]
    width = rng.uniform(*wr)
    if kind == "bed":  # beds stand head to the wall
        width, depth = rng.uniform(*wr), CATALOGUE["bed"][1]
    side = rng.choice(["-z", "+z", "-x", "+x"])
    gap = WALL_THICKNESS / 2 + 0.02
    for _ in range(12):
        if side in ("-z", "+z"):
            if room.w < width + 0.2:
                return None
            x0 = rng.uniform(room.x0 + gap, room.x1 - gap - width)
            z0 = room.z0 + gap if side == "-z" else room.z1 - gap - depth
            rect, facing = Rect(x0, z0, x0 + width, z0 + depth), "+z" if side == "-z" else "-z"
        else:
            if room.d < width + 0.2:
                return None
            z0 = rng.uniform(room.z0 + gap, room.z1 - gap - width)
            x0 = room.x0 + gap if side == "-x" else room.x1 - gap - depth
            rect, facing = Rect(x0, z0, x0 + depth, z0 + width), "+x" if side == "-x" else "-x"
        if not _occupied(rect.grow(0.05), taken):
            surfaces = [Surface(rect.grow(-SURFACE_MARGIN), h) for h in tops]
            return Furniture(kind, rect, height, facing, style, kind not in ("counter", "wardrobe"), surfaces)
    return None


def _centre_piece(kind: str, room: Rect, rng: np.random.Generator, taken: list[Rect], style: int) -> Furniture | None:
    wr, dr, height = CENTRE_PIECES[kind]
    w, d = rng.uniform(*wr), rng.uniform(*dr)
    if rng.random() < 0.5:
        w, d = d, w
    for _ in range(12):
        if room.w < w + 1.6 or room.d < d + 1.6:
            return None
        x0 = rng.uniform(room.x0 + 0.8, room.x1 - 0.8 - w)
        z0 = rng.uniform(room.z0 + 0.8, room.z1 - 0.8 - d)
        rect = Rect(x0, z0, x0 + w, z0 + d)
        if not _occupied(rect.grow(0.6), taken):
            return Furniture(kind, rect, height, "+z", style, True, [Surface(rect.grow(-SURFACE_MARGIN), height)])
    return None


def furnish(apartment: Apartment, rng: np.random.Generator, keep: list[Furniture] | None = None) -> list[Furniture]:
    """Furniture for every room: along walls and one centre piece; ``keep`` pieces stay where they are."""
    furniture = list(keep or [])
    taken = [f.rect for f in furniture] + [d.grow(0.75) for d in apartment.doors]
    for room in apartment.rooms:
        area = room.area
        kinds = ["counter", "shelf", "cabinet", "sofa", "tv_stand", "desk", "bed", "nightstand", "wardrobe"]
        n_wall = int(np.clip(round(area / 5.0 + rng.uniform(0.5, 1.5)), 2, 6))
        for kind in rng.choice(kinds, size=n_wall, replace=False):
            piece = _against_wall(str(kind), room, rng, taken, int(rng.integers(0, 4)))
            if piece:
                furniture.append(piece)
                taken.append(piece.rect)
        centre = "table" if rng.random() < 0.6 else "coffee_table"
        piece = _centre_piece(centre, room, rng, taken, int(rng.integers(0, 4)))
        if piece:
            furniture.append(piece)
            taken.append(piece.rect)
        # Things stand on furniture: a room whose pieces have no surface gets one that has (else all its objects
        # would end up on the floor, where a camera at 1 m sees them only from afar).
        in_room = [f for f in furniture if f.rect.overlaps(room)]
        for kind in SURFACE_KINDS if not any(f.surfaces for f in in_room) else ():
            piece = _against_wall(kind, room, rng, taken, int(rng.integers(0, 4)))
            if piece:
                furniture.append(piece)
                taken.append(piece.rect)
                break
    return furniture


CLUTTER_KINDS = ("books", "vase", "carton", "plant", "lamp", "mug", "tin")


def place_things(
    furniture: list[Furniture],
    apartment: Apartment,
    instances: list[int],
    footprints: dict[int, float],
    rng: np.random.Generator,
    clutter_per_room: tuple[int, int] = (3, 7),
) -> tuple[list[Placement], list[Placement]]:
    """Put each instance on a random surface (or, rarely, the floor by a wall), then clutter.

    ``footprints`` gives each instance's radius in the floor plane, to keep things from overlapping.
    """
    surfaces = [s for f in furniture for s in f.surfaces if s.rect.w > 0.12 and s.rect.d > 0.12]
    weights = np.array([s.rect.area**0.5 for s in surfaces])
    placed: list[tuple[float, float, float, float]] = []  # x, z, height, radius

    def put(radius: float, on_floor: bool) -> tuple[float, float, float] | None:
        for _ in range(200 if on_floor else 40):
            if on_floor or not surfaces:
                room = apartment.rooms[rng.integers(len(apartment.rooms))]
                x, z, h = (
                    rng.uniform(room.x0 + 0.15, room.x1 - 0.15),
                    rng.uniform(room.z0 + 0.15, room.z1 - 0.15),
                    0.0,
                )
                if any(f.rect.grow(radius).overlaps(Rect(x, z, x, z)) for f in furniture):
                    continue
                if min(x - room.x0, room.x1 - x, z - room.z0, room.z1 - z) > 0.35:
                    continue  # floor things stand by a wall, out of the robot's way
            else:
                s = surfaces[rng.choice(len(surfaces), p=weights / weights.sum())]
                r = s.rect.grow(-radius)
                if r.w <= 0 or r.d <= 0:
                    continue
                x, z, h = rng.uniform(r.x0, r.x1), rng.uniform(r.z0, r.z1), s.height
            if all(abs(h - ph) > 0.2 or np.hypot(x - px, z - pz) > radius + pr + 0.02 for px, pz, ph, pr in placed):
                placed.append((x, z, h, radius))
                return x, z, h
        return None

    objects = []
    for inst in instances:
        spot = put(footprints[inst], on_floor=rng.random() < 0.05) or put(footprints[inst], on_floor=True)
        if spot:
            objects.append(Placement(*spot, yaw=rng.uniform(0, 2 * np.pi), instance=inst))
    clutter = []
    for _ in apartment.rooms:
        for _ in range(int(rng.integers(*clutter_per_room))):
            kind = str(rng.choice(CLUTTER_KINDS))
            spot = put(0.09, on_floor=kind == "plant" and rng.random() < 0.5)
            if spot:
                clutter.append(
                    Placement(*spot, yaw=rng.uniform(0, 2 * np.pi), clutter=kind, style=int(rng.integers(8)))
                )
    return objects, clutter


def decorate(apartment: Apartment, rng: np.random.Generator):
    """Pictures on walls and rugs on floors."""
    pictures = []
    for wall in apartment.walls:
        length = np.hypot(wall.x1 - wall.x0, wall.z1 - wall.z0)
        if length > 1.5 and rng.random() < 0.5:
            pictures.append((wall, rng.uniform(0.5, length - 0.5), rng.uniform(1.3, 1.7), int(rng.integers(8))))
    rugs = []
    for room in apartment.rooms:
        if rng.random() < 0.5:
            cx, cz = room.centre
            w, d = rng.uniform(1.2, min(2.4, room.w - 0.6)), rng.uniform(0.9, min(1.8, room.d - 0.6))
            rugs.append((Rect(cx - w / 2, cz - d / 2, cx + w / 2, cz + d / 2), int(rng.integers(8))))
    return pictures, rugs


def arrange(
    apartment: Apartment,
    instances: list[int],
    footprints: dict[int, float],
    rng: np.random.Generator,
    previous: Arrangement | None = None,
) -> Arrangement:
    """Furnish and fill an apartment; given ``previous``, keep its fixed and most movable furniture (AVD's ``_2``)."""
    keep = None
    if previous is not None:
        keep = [f for f in previous.furniture if not f.movable or rng.random() < 0.6]
    furniture = furnish(apartment, rng, keep)
    objects, clutter = place_things(furniture, apartment, instances, footprints, rng)
    pictures, rugs = (previous.pictures, previous.rugs) if previous else decorate(apartment, rng)
    return Arrangement(furniture, objects, clutter, pictures, rugs)
