"""Robot positions on free floor and AVD's pose graph between them.

Positions lie on a jittered grid; each has 12 headings 30° apart. A translation from heading k goes to the
neighbouring position nearest to that direction (forward: k, right: k+3, backward: k+6, left: k+9, since the camera's
right is its heading + 90°). A move exists only if its reverse leads back (so forward then backward returns) and the
way between is free. Only the largest connected set of positions is kept, so every image reaches every other.
"""

from __future__ import annotations

import numpy as np
from avos.synthetic.layout import Rect
from avos.synthetic.scene import GRID
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

HEADINGS = 12
ROBOT_RADIUS = 0.2
MAX_ANGLE = np.radians(22.5)


def _clearance_at(clearance: np.ndarray, bounds: Rect, pts: np.ndarray) -> np.ndarray:
    ix = np.clip(((pts[..., 0] - bounds.x0) / GRID).astype(int), 0, clearance.shape[1] - 1)
    iz = np.clip(((pts[..., 1] - bounds.z0) / GRID).astype(int), 0, clearance.shape[0] - 1)
    return clearance[iz, ix]


def sample_positions(clearance: np.ndarray, bounds: Rect, spacing: float, rng: np.random.Generator) -> np.ndarray:
    """Jittered-grid positions (x, z) with at least the robot's radius of free floor around them."""
    ox, oz = rng.uniform(0, spacing, 2)
    xs = np.arange(bounds.x0 + ox, bounds.x1, spacing)
    zs = np.arange(bounds.z0 + oz, bounds.z1, spacing)
    pts = np.stack(np.meshgrid(xs, zs), -1).reshape(-1, 2)
    pts = pts + rng.uniform(-0.12, 0.12, pts.shape) * spacing
    return pts[_clearance_at(clearance, bounds, pts) >= ROBOT_RADIUS]


def neighbours(positions: np.ndarray, clearance: np.ndarray, bounds: Rect, spacing: float) -> np.ndarray:
    """``nb[p, a]``: the position reached from ``p`` towards direction ``a``·30°, or -1; symmetric by construction."""
    n = len(positions)
    delta = positions[None, :, :] - positions[:, None, :]  # [p, q, 2]
    dist = np.linalg.norm(delta, axis=-1)
    angle = np.arctan2(delta[..., 1], delta[..., 0])
    # the way between must be free: sample the segment
    ts = np.linspace(0.0, 1.0, 7)[1:-1]
    near = (dist > 0.55 * spacing) & (dist < 1.6 * spacing)
    pi, qi = np.nonzero(near)
    mids = positions[pi][:, None, :] + ts[None, :, None] * (positions[qi] - positions[pi])[:, None, :]
    ok = (_clearance_at(clearance, bounds, mids) >= ROBOT_RADIUS * 0.8).all(axis=1)
    passable = np.zeros((n, n), bool)
    passable[pi[ok], qi[ok]] = True
    nb = np.full((n, HEADINGS), -1, dtype=np.int64)
    for a in range(HEADINGS):
        off = np.abs((angle - a * 2 * np.pi / HEADINGS + np.pi) % (2 * np.pi) - np.pi)
        score = np.where(passable & (off <= MAX_ANGLE), off * spacing * 2 + np.abs(dist - spacing), np.inf)
        best = score.argmin(axis=1)
        nb[:, a] = np.where(np.isfinite(score[np.arange(n), best]), best, -1)
    for a in range(HEADINGS):  # keep a move only if the opposite move leads back
        q = nb[:, a]
        back = np.where(q >= 0, nb[np.maximum(q, 0), (a + HEADINGS // 2) % HEADINGS], -1)
        nb[:, a] = np.where(back == np.arange(n), q, -1)
    return nb


def largest_component(nb: np.ndarray) -> np.ndarray:
    """Indices of the positions in the largest connected set."""
    p, a = np.nonzero(nb >= 0)
    n = len(nb)
    graph = coo_matrix((np.ones(len(p)), (p, nb[p, a])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    return np.flatnonzero(labels == np.bincount(labels).argmax())


def pose_graph(nb: np.ndarray) -> np.ndarray:
    """Image moves [N, 6] (forward, backward, left, right, rotate_ccw, rotate_cw) for image = position·12 + heading."""
    n = len(nb)
    pos = np.repeat(np.arange(n), HEADINGS)
    k = np.tile(np.arange(HEADINGS), n)

    def translate(offset: int) -> np.ndarray:
        q = nb[pos, (k + offset) % HEADINGS]
        return np.where(q >= 0, q * HEADINGS + k, -1)

    return np.stack(
        [
            translate(0),
            translate(6),
            translate(9),
            translate(3),
            pos * HEADINGS + (k - 1) % HEADINGS,
            pos * HEADINGS + (k + 1) % HEADINGS,
        ],
        axis=1,
    )


def build_pose_graph(
    clearance: np.ndarray, bounds: Rect, spacing: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Positions [P, 2] and image moves [P·12, 6] of one connected scan."""
    positions = sample_positions(clearance, bounds, spacing, rng)
    nb = neighbours(positions, clearance, bounds, spacing)
    keep = largest_component(nb)
    remap = np.full(len(positions), -1)
    remap[keep] = np.arange(len(keep))
    nb = nb[keep]
    nb = np.where(nb >= 0, remap[np.maximum(nb, 0)], -1)
    return positions[keep], pose_graph(nb)
