"""An episode's frames as files: thinned to at most GIF_FRAMES with both ends kept, shrunk, encoded."""

import io

import numpy as np
from avos.drawing.frames import GIF_WIDTH, gif_bytes, png_bytes, shrink, thin
from PIL import Image


def test_thin_keeps_the_first_and_last_frames_evenly_spaced():
    frames = [np.full((2, 2, 3), k, np.uint8) for k in range(100)]
    kept = thin(frames, most=5)
    assert [int(f[0, 0, 0]) for f in kept] == [0, 25, 50, 74, 99]
    assert thin(frames[:3], most=5) == frames[:3]


def test_frames_shrink_to_the_gif_width_and_encode_losslessly_as_png():
    frame = np.random.default_rng(0).integers(0, 255, (540, 960, 3), dtype=np.uint8)
    small = shrink(frame)
    assert small.shape == (450, GIF_WIDTH, 3)
    assert np.array_equal(np.asarray(Image.open(io.BytesIO(png_bytes(small)))), small)


def test_gif_holds_every_frame_and_the_last_longer():
    frames = [np.full((8, 8, 3), 40 * k, np.uint8) for k in range(3)]
    gif = Image.open(io.BytesIO(gif_bytes(frames)))
    durations = []
    for k in range(gif.n_frames):
        gif.seek(k)
        durations.append(gif.info["duration"])
    assert gif.n_frames == 3 and durations[-1] > durations[0]
