"""The animation writer: blitted frames against full redraws, and the GIF against its frames."""

import io

import numpy as np
import pytest
from PIL import Image

from l1coord.errors import ShapeError, ValidationError
from l1coord.plotting.common import render_frames, write_gif


def _figure():
    from matplotlib.figure import Figure

    fig = Figure(figsize=(3, 2))
    ax = fig.subplots()
    ax.set_xlim(-1, 11)  # moving artists stay off the spines (which a full draw puts on top)
    ax.set_ylim(-1, 11)
    ax.plot([0, 10], [5, 5], color="0.7")  # static
    (dots,) = ax.plot([], [], "o", color="#1f77b4", ms=5)
    (star,) = ax.plot([], [], "*", color="#d62728", ms=9)
    head = ax.set_title("")

    def update(k):
        dots.set_data([k, 9 - k, 5], [2, 8, k])
        star.set_data([k / 2], [9 - k / 2])
        head.set_text(f"t = {k:.2f} s")

    return fig, [dots, star, head], update


def _full_render(k, dpi):
    fig, _, update = _figure()
    update(k)
    buf = io.BytesIO()
    fig.savefig(buf, format="rgba", dpi=dpi)
    w, h = (int(round(x * dpi)) for x in fig.get_size_inches())
    return np.frombuffer(buf.getvalue(), np.uint8).reshape(h, w, 4)[..., :3]


def test_blitted_frames_equal_full_redraws():
    fig, moving, update = _figure()
    keys = [0, 3, 7, 3]
    images = render_frames(fig, moving, update, keys, dpi=60)
    assert len(images) == 4
    for k, im in zip(keys, images):
        assert im.dtype == np.uint8 and im.shape == (120, 180, 3)
        np.testing.assert_array_equal(im, _full_render(k, 60))
    assert not np.array_equal(images[0], images[1])
    np.testing.assert_array_equal(images[1], images[3])  # no trace of the frames between


def _decode(path):
    with Image.open(path) as im:
        n = im.n_frames
        frames, durations = [], []
        for k in range(n):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB")))
            durations.append(im.info["duration"])
        return frames, durations, im.info.get("loop")


def test_gif_of_few_colours_round_trips_exactly(tmp_path):
    rng = np.random.default_rng(2)
    colours = rng.integers(0, 256, (40, 3), dtype=np.uint8)
    images = [colours[rng.integers(0, 40, (30, 50))] for _ in range(9)]
    images[4] = images[3].copy()
    images[4][0, 0] = colours[(list(map(tuple, colours)).index(tuple(images[3][0, 0])) + 1) % 40]
    path = tmp_path / "a.gif"
    write_gif(path, images, fps=4)
    frames, durations, loop = _decode(path)
    assert len(frames) == 9
    for got, want in zip(frames, images):
        np.testing.assert_array_equal(got, want)
    assert durations == [250] * 9 and loop == 0


def test_gif_colours_beyond_the_palette_take_the_nearest(tmp_path):
    base = np.zeros((20, 20, 3), np.uint8)
    base[:10] = 255  # white and black halves
    odd = base.copy()
    odd[0, 0] = (250, 250, 250)  # near white, in no sampled image
    odd[15, 15] = (3, 0, 4)  # near black
    flipped = base[::-1].copy()
    write_gif(tmp_path / "b.gif", [base, odd, flipped], fps=10, palette_from=1)
    frames, durations, _ = _decode(tmp_path / "b.gif")
    # odd maps onto base exactly, and identical consecutive frames are merged
    assert len(frames) == 2 and durations == [200, 100]
    np.testing.assert_array_equal(frames[0], base)
    np.testing.assert_array_equal(frames[1], flipped)


def test_gif_bad_input(tmp_path):
    with pytest.raises(ValidationError, match="images"):
        write_gif(tmp_path / "c.gif", [], fps=10)
    with pytest.raises(ShapeError, match="images"):
        write_gif(tmp_path / "c.gif", [np.zeros((4, 4, 3), np.uint8), np.zeros((4, 5, 3))], 10)
