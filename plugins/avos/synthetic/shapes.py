"""Solid shapes as textured quads: boxes (furniture, walls, packages) and upright prisms (bottles, cans, cups)."""

from __future__ import annotations

import numpy as np
from avos.synthetic.render import MeshBuilder

UP = np.array([0.0, 1.0, 0.0])


def _yaw_axes(yaw: float) -> tuple[np.ndarray, np.ndarray]:
    return np.array([np.cos(yaw), 0.0, np.sin(yaw)]), np.array([-np.sin(yaw), 0.0, np.cos(yaw)])


def add_box(
    b: MeshBuilder,
    centre_xz,
    bottom: float,
    size,
    textures: dict[str, int] | int,
    yaw: float = 0.0,
    repeat: float | None = 0.5,
    instance: int = 0,
    faces: tuple[str, ...] = ("front", "back", "left", "right", "top", "bottom"),
) -> None:
    """Add a box standing on height ``bottom``.

    Parameters
    ----------
    b
        The mesh builder.
    centre_xz
        Centre of the footprint (x, z).
    bottom
        Height of the bottom face.
    size
        (length along the yaw axis, height, depth across it).
    textures
        One texture for all faces, or per face name (``front`` faces +across, ``top``, ``side`` for the rest...).
    yaw
        Rotation about the vertical axis (radians).
    repeat
        Metres per texture repeat; ``None`` stretches one texture over each face (labels).
    instance
        AVD instance id of an object, 0 for scenery.
    faces
        The faces to draw (a wall segment against another needs no end faces).
    """
    ax, az = _yaw_axes(yaw)
    lx, hy, dz = (s / 2 for s in size)
    c = np.array([centre_xz[0], bottom + hy, centre_xz[1]])
    spec = {  # normal, in-plane u axis, v axis (down), u half-length, v half-length
        "front": (az, ax, -UP, lx, hy),
        "back": (-az, -ax, -UP, lx, hy),
        "right": (ax, -az, -UP, dz, hy),
        "left": (-ax, az, -UP, dz, hy),
        "top": (UP, ax, az, lx, dz),
        "bottom": (-UP, ax, -az, lx, dz),
    }
    half = {"front": dz, "back": dz, "right": lx, "left": lx, "top": hy, "bottom": hy}
    for name in faces:
        n, u, v, hu, hv = spec[name]
        centre = c + n * half[name]
        corners = np.array(
            [
                centre - u * hu - v * hv,
                centre + u * hu - v * hv,
                centre + u * hu + v * hv,
                centre - u * hu + v * hv,
            ]
        )
        tex = textures if isinstance(textures, int) else textures.get(name, textures.get("side"))
        origin = corners[0]
        if repeat is None:
            ua, va = u * 2 * hu, v * 2 * hv
        else:
            ua, va = u * repeat, v * repeat
        b.add_quad(corners, n, tex, origin, ua, va, instance)


def add_prism(
    b: MeshBuilder,
    centre_xz,
    bottom: float,
    radius: float,
    height: float,
    side_texture: int,
    cap_texture: int,
    sides: int = 10,
    top_radius: float | None = None,
    yaw: float = 0.0,
    instance: int = 0,
    label_repeats: int = 1,
) -> None:
    """Add an upright prism (a cylinder of ``sides`` faces, optionally tapered) with a top cap.

    The side texture wraps around once (``label_repeats`` times) so a label reads around the bottle.
    """
    top_radius = radius if top_radius is None else top_radius
    angles = yaw + np.arange(sides + 1) * 2 * np.pi / sides
    cx, cz = centre_xz
    ring = np.stack([np.cos(angles), np.zeros_like(angles), np.sin(angles)], 1)
    lo = np.array([cx, bottom, cz]) + ring * radius
    hi = np.array([cx, bottom + height, cz]) + ring * top_radius
    for i in range(sides):
        corners = np.array([hi[i + 1], hi[i], lo[i], lo[i + 1]])
        mid = (angles[i] + angles[i + 1]) / 2
        normal = np.array([np.cos(mid), (radius - top_radius) / height, np.sin(mid)])
        # u runs along the label: the full circumference is `label_repeats` repeats of the texture.
        u_axis = (corners[1] - corners[0]) * sides / label_repeats
        v_axis = corners[3] - corners[0]
        b.add_quad(corners, normal, side_texture, corners[0], -u_axis, v_axis, instance)
    top = hi[:sides]
    r = max(top_radius, 1e-3)
    for k in range(1, sides - 1, 2):  # the cap as a fan of convex quads
        idx = [0, k, k + 1, min(k + 2, sides - 1)]
        b.add_quad(top[idx], UP, cap_texture, top[0], np.array([2 * r, 0, 0]), np.array([0, 0, 2 * r]), instance)
