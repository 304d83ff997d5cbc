"""A small deferred rasteriser for scenes of textured convex quads: colour, depth and instance ids.

Every surface of the synthetic world is a planar convex quad with a texture and an affine uv map. A frame is drawn
in two passes: each visible quad is rasterised into a depth buffer and a quad-id buffer (plane depth solved per
pixel, so perspective and occlusion are exact); then one vectorised pass shades every pixel from its quad's texture,
normal and the scene's lights. Near-plane clipping keeps walls and floors that pass behind the camera correct.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from avos.dataset.scan import Intrinsics

NEAR = 0.05  # metres


@dataclass
class Mesh:
    """A scene as arrays of quads (F of them); build it with :class:`MeshBuilder`."""

    corners: np.ndarray  # float64 [F, 4, 3] world coordinates, convex, any winding
    normals: np.ndarray  # float64 [F, 3] unit, pointing to the side that is drawn
    u_map: np.ndarray  # float64 [F, 4] u = u_map[:3]·p + u_map[3] (texture repeats)
    v_map: np.ndarray  # float64 [F, 4]
    texture: np.ndarray  # int32 [F] index into ``textures``
    instance: np.ndarray  # int32 [F] AVD instance id, 0 = not a target object
    textures: np.ndarray  # uint8 [T, S, S, 3] RGB


@dataclass
class MeshBuilder:
    """Collects quads and textures, then freezes them into a :class:`Mesh`."""

    texture_size: int = 64
    _quads: list = field(default_factory=list)
    _textures: list = field(default_factory=list)

    def add_texture(self, image: np.ndarray) -> int:
        """Register an RGB uint8 texture (resized to the builder's size); return its index."""
        s = self.texture_size
        if image.shape[:2] != (s, s):
            image = cv2.resize(image, (s, s), interpolation=cv2.INTER_AREA)
        self._textures.append(image.astype(np.uint8))
        return len(self._textures) - 1

    def add_quad(
        self,
        corners: np.ndarray,
        normal: np.ndarray,
        texture: int,
        uv_origin: np.ndarray,
        u_axis: np.ndarray,
        v_axis: np.ndarray,
        instance: int = 0,
    ) -> None:
        """Add one quad; ``u_axis``/``v_axis`` are world vectors spanning one texture repeat from ``uv_origin``."""
        u_axis, v_axis = np.asarray(u_axis, float), np.asarray(v_axis, float)
        # Dual basis: u = ((p - o)·u*) with u*·u_axis = 1, u*·v_axis = 0 (and likewise for v).
        gram = np.array([[u_axis @ u_axis, u_axis @ v_axis], [u_axis @ v_axis, v_axis @ v_axis]])
        inv = np.linalg.inv(gram)
        u_star = inv[0, 0] * u_axis + inv[0, 1] * v_axis
        v_star = inv[1, 0] * u_axis + inv[1, 1] * v_axis
        o = np.asarray(uv_origin, float)
        n = np.asarray(normal, float)
        self._quads.append(
            (
                np.asarray(corners, float),
                n / np.linalg.norm(n),
                np.append(u_star, -u_star @ o),
                np.append(v_star, -v_star @ o),
                texture,
                instance,
            )
        )

    def build(self) -> Mesh:
        """Freeze the quads into arrays."""
        cols = list(zip(*self._quads, strict=True))
        return Mesh(
            corners=np.stack(cols[0]),
            normals=np.stack(cols[1]),
            u_map=np.stack(cols[2]),
            v_map=np.stack(cols[3]),
            texture=np.array(cols[4], dtype=np.int32),
            instance=np.array(cols[5], dtype=np.int32),
            textures=np.stack(self._textures),
        )


@dataclass
class Camera:
    """A pinhole camera: intrinsics, world→camera rotation ``R`` (camera x right, y down, z forward), centre ``c``."""

    intrinsics: Intrinsics
    R: np.ndarray
    c: np.ndarray

    @staticmethod
    def horizontal(width: int, height: int, hfov_deg: float, position, heading: float, pitch: float = 0.0):
        """A camera at ``position`` looking along ``(cos heading, 0, sin heading)`` (y up), tilted by ``pitch``."""
        fx = (width / 2) / np.tan(np.radians(hfov_deg) / 2)
        ch, sh, cp, sp = np.cos(heading), np.sin(heading), np.cos(pitch), np.sin(pitch)
        forward = np.array([ch * cp, sp, sh * cp])
        right = np.array([-sh, 0.0, ch])
        down = np.cross(forward, right)
        R = np.stack([right, down, forward])
        return Camera(Intrinsics(width, height, fx, fx, width / 2, height / 2), R, np.asarray(position, float))


@dataclass
class Lights:
    """Ambient light plus point lights, each with an RGB intensity."""

    ambient: np.ndarray  # [3]
    positions: np.ndarray  # [L, 3]
    colours: np.ndarray  # [L, 3]
    falloff: float = 3.0  # metres at which a light's intensity halves


def _clip_near(poly: np.ndarray) -> np.ndarray:
    """Sutherland–Hodgman clip of a camera-frame polygon against z ≥ NEAR."""
    out = []
    n = len(poly)
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        ina, inb = a[2] >= NEAR, b[2] >= NEAR
        if ina:
            out.append(a)
        if ina != inb:
            t = (NEAR - a[2]) / (b[2] - a[2])
            out.append(a + t * (b - a))
    return np.array(out)


class Renderer:
    """Draws one :class:`Mesh` from many cameras of the same intrinsics."""

    def __init__(self, mesh: Mesh, lights: Lights):
        self.mesh = mesh
        self.lights = lights
        self._grid_key = None
        s = mesh.textures.shape[1]
        self._texels = mesh.textures.reshape(-1, 3)
        self._tex_base = (mesh.texture.astype(np.int64) * s * s).astype(np.int64)

    def _rays(self, cam: Camera) -> tuple[np.ndarray, np.ndarray]:
        """Normalised image coordinates of pixel centres: x per column [W], y per row [H]."""
        k = cam.intrinsics
        if k != self._grid_key:
            self._xt = ((np.arange(k.width) + 0.5 - k.cx) / k.fx).astype(np.float32)
            self._yt = ((np.arange(k.height) + 0.5 - k.cy) / k.fy).astype(np.float32)
            self._grid_key = k
        return self._xt, self._yt

    def rasterise(self, cam: Camera) -> tuple[np.ndarray, np.ndarray]:
        """Depth along the optical axis (inf where empty) and the quad index per pixel (-1 where empty)."""
        m = self.mesh
        k = cam.intrinsics
        W, H = k.width, k.height
        xt, yt = self._rays(cam)
        zbuf = np.full((H, W), np.inf, np.float32)
        fbuf = np.full((H, W), -1, dtype=np.int32)
        pc = (m.corners - cam.c) @ cam.R.T  # [F, 4, 3] camera frame
        nc = m.normals @ cam.R.T
        offset = np.einsum("fk,fk->f", nc, pc[:, 0])  # plane: nc·X = offset
        z = pc[..., 2]
        ahead = z > NEAR
        all_ahead = ahead.all(axis=1)
        zs = np.maximum(z, NEAR)
        proj = np.stack([pc[..., 0] / zs * k.fx + k.cx, pc[..., 1] / zs * k.fy + k.cy], -1)
        lo, hi = proj.min(1), proj.max(1)
        # Drawn side faces the camera, something is ahead, and (if wholly ahead) it overlaps the image.
        visible = (offset < -1e-9) & ahead.any(axis=1)
        visible &= ~all_ahead | ((hi[:, 0] > 0) & (lo[:, 0] < W) & (hi[:, 1] > 0) & (lo[:, 1] < H))
        for f in np.flatnonzero(visible):
            if all_ahead[f]:
                uv = proj[f]
            else:
                poly = _clip_near(pc[f])
                if len(poly) < 3:
                    continue
                uv = np.stack([poly[:, 0] / poly[:, 2] * k.fx + k.cx, poly[:, 1] / poly[:, 2] * k.fy + k.cy], 1)
            x0, y0 = np.maximum(np.floor(uv.min(0)).astype(int), 0)
            x1, y1 = np.minimum(np.ceil(uv.max(0)).astype(int), (W, H))
            if x0 >= x1 or y0 >= y1:
                continue
            mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
            cv2.fillConvexPoly(mask, np.round((uv - [x0, y0]) * 16).astype(np.int32), 1, cv2.LINE_8, 4)
            n = nc[f]
            with np.errstate(divide="ignore", invalid="ignore"):
                depth = np.float32(offset[f]) / (n[0] * xt[None, x0:x1] + n[1] * yt[y0:y1, None] + n[2])
            zview = zbuf[y0:y1, x0:x1]
            win = mask.view(bool) & (depth > NEAR) & (depth < zview)
            zview[win] = depth[win]
            fbuf[y0:y1, x0:x1][win] = f
        return zbuf, fbuf

    def shade(self, cam: Camera, zbuf: np.ndarray, fbuf: np.ndarray, background=(0, 0, 0)) -> np.ndarray:
        """Colour (float32 RGB in [0, ~1]) of every pixel from its quad's texture, normal and the lights."""
        m, lights = self.mesh, self.lights
        xt, yt = self._rays(cam)
        hit = fbuf >= 0
        f = np.where(hit, fbuf, 0)
        z = np.where(hit, zbuf, 0).astype(np.float32)
        # Texture coordinates are affine in the camera ray: u = (u·c + b) + z (R u)·(x, y, 1), per quad.
        s = m.textures.shape[1]
        coords = []
        for uv_map in (m.u_map, m.v_map):
            alpha = (uv_map[:, :3] @ cam.c + uv_map[:, 3]).astype(np.float32)
            beta = (uv_map[:, :3] @ cam.R.T).astype(np.float32)
            t = alpha[f] + z * (beta[f, 0] * xt[None, :] + beta[f, 1] * yt[:, None] + beta[f, 2])
            coords.append(np.floor(t * s).astype(np.int64) % s)
        albedo = self._texels[self._tex_base[f] + coords[1] * s + coords[0]].astype(np.float32) * np.float32(1 / 255)
        # World position of each pixel for the point lights.
        ray = cam.R.T.astype(np.float32)  # columns: world directions of camera x, y, z
        px = cam.c[0] + z * (ray[0, 0] * xt[None, :] + ray[0, 1] * yt[:, None] + ray[0, 2])
        py = cam.c[1] + z * (ray[1, 0] * xt[None, :] + ray[1, 1] * yt[:, None] + ray[1, 2])
        pz = cam.c[2] + z * (ray[2, 0] * xt[None, :] + ray[2, 1] * yt[:, None] + ray[2, 2])
        normals = m.normals.astype(np.float32)[f]
        light = np.zeros_like(albedo) + lights.ambient.astype(np.float32)
        for lp, lc in zip(lights.positions, lights.colours, strict=True):
            dx, dy, dz = lp[0] - px, lp[1] - py, lp[2] - pz
            dist2 = dx * dx + dy * dy + dz * dz + np.float32(1e-6)
            inv = 1.0 / np.sqrt(dist2)
            lambert = np.clip((normals[..., 0] * dx + normals[..., 1] * dy + normals[..., 2] * dz) * inv, 0, 1)
            gain = lambert / (1.0 + dist2 * np.float32(1 / lights.falloff**2))
            light += gain[..., None] * lc.astype(np.float32)
        out = albedo * light
        out[~hit] = background
        return out
