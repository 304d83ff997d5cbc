"""An episode's frames as files: shrunk and thinned for an animated GIF, encoded as PNG or GIF."""

from __future__ import annotations

import io
from collections.abc import Sequence

import cv2
import numpy as np
from PIL import Image

GIF_WIDTH = 800  # frames are shrunk (from 960 px wide, text still readable) and thinned: the page inlines them
GIF_FRAMES = 40  # at most; a longer episode shows evenly spaced poses, its start and end included
FRAME_MS, LAST_FRAME_MS = 300, 2000


def png_bytes(frame: np.ndarray) -> bytes:
    """An RGB frame as PNG."""
    buffer = io.BytesIO()
    Image.fromarray(frame).save(buffer, format="PNG", optimize=True)
    return buffer.getvalue()


def shrink(frame: np.ndarray, width: int = GIF_WIDTH) -> np.ndarray:
    """``frame`` scaled to ``width`` pixels wide."""
    h, w = frame.shape[:2]
    return cv2.resize(frame, (width, round(h * width / w)), interpolation=cv2.INTER_AREA)


def thin(frames: Sequence[np.ndarray], most: int = GIF_FRAMES) -> list[np.ndarray]:
    """At most ``most`` of ``frames``, evenly spaced, the first and the last included."""
    if len(frames) <= most:
        return list(frames)
    return [frames[i] for i in np.linspace(0, len(frames) - 1, most).round().astype(int)]


def gif_bytes(frames: Sequence[np.ndarray]) -> bytes:
    """The frames as a looping GIF, the last held longer; one palette for all frames (drawn from a few of them,
    without dithering) keeps the file about a third smaller than a palette per frame."""
    sample = np.vstack([frames[i] for i in np.linspace(0, len(frames) - 1, min(len(frames), 4)).astype(int)])
    palette = Image.fromarray(sample).quantize(256, dither=Image.Dither.NONE)
    images = [Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    buffer = io.BytesIO()
    durations = [FRAME_MS] * (len(images) - 1) + [LAST_FRAME_MS]
    images[0].save(buffer, format="GIF", save_all=True, append_images=images[1:], duration=durations, loop=0,
                   optimize=True)  # fmt: skip
    return buffer.getvalue()
