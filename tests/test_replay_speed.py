"""The fast paths of ``twinlift view`` draw what the slow ones drew.

The GIF is rendered by blitting (static background once, moving artists per frame, readout by
Pillow) and quantized to one palette; the HTML frames are plain dicts instead of validated
``go.Frame`` objects. Each test compares the fast result with the straightforward one.
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from PIL import Image

import twinlift as tl
from twinlift.viz import animate, html

DURATION = 2.0
FPS = 4.0


@pytest.fixture(scope="module")
def result():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        return tl.simulate(tl.Scenario.preset("paper"), duration=DURATION)


def _full_redraw(result, k: int) -> np.ndarray:
    """Frame k drawn the slow way: update the artists, redraw the whole figure (RGB)."""
    scene = animate.replay_scene(result, fps=FPS)
    artists = animate._Artists(scene, (7.2, 5.4), 90, 24.0, -58.0)
    artists.update(k)
    artists.fig.canvas.draw()
    rgba = np.asarray(artists.fig.canvas.buffer_rgba())
    return rgba[..., :3].astype(float)


def test_blitted_frames_match_a_full_redraw(result):
    scene = animate.replay_scene(result, fps=FPS)
    artists = animate._Artists(scene, (7.2, 5.4), 90, 24.0, -58.0)
    frames = [np.asarray(f, dtype=float) for f in animate._blit_frames(artists)]
    assert len(frames) == scene.n_frames
    for k in (0, scene.n_frames // 2, scene.n_frames - 1):
        full = _full_redraw(result, k)
        assert frames[k].shape == full.shape
        # the readout (top band) is drawn by Pillow: same text, slightly different glyphs
        body = slice(int(0.14 * full.shape[0]), None)
        diff = np.abs(frames[k][body] - full[body])
        assert diff.mean() < 0.5, (k, diff.mean())
        assert (diff.max(axis=2) > 60).mean() < 2e-3, k
        # the readout band (below the title): as much ink, in the same place
        band = slice(int(0.07 * full.shape[0]), body.start)
        ink_fast, ink_full = (255.0 - frames[k][band]).sum(), (255.0 - full[band]).sum()
        assert 0.7 < ink_fast / ink_full < 1.4, (k, ink_fast / ink_full)
        cols = np.arange(full.shape[1])
        centre = [((255.0 - f[band]).sum(axis=(0, 2)) * cols).sum() / (255.0 - f[band]).sum()
                  for f in (frames[k], full)]
        assert abs(centre[0] - centre[1]) < 8, (k, centre)
    assert np.abs(frames[0] - frames[-1]).mean() > 0.5  # the scene moves


def test_gif_background_is_near_white_and_the_same_in_every_frame(result, tmp_path):
    path = animate.write_gif(result, tmp_path / "a.gif", fps=FPS)
    with Image.open(path) as im:
        n = im.n_frames
        assert n == animate.frame_indices(result.t, 1.0, FPS)[0].size
        corners = set()
        for k in range(n):
            im.seek(k)
            rgb = im.convert("RGB")
            corners.add(rgb.getpixel((2, rgb.height - 2)))
    assert len(corners) == 1  # no flicker when the GIF loops
    assert min(next(iter(corners))) >= 245


def test_trail_samples_are_strided_and_end_at_the_current_sample():
    assert animate.trail_samples(5, 9).tolist() == [5, 6, 7, 8, 9]
    idx = animate.trail_samples(100, 2100, points=200)
    assert idx[0] == 100 and idx[-1] == 2100
    assert np.all(np.diff(idx) > 0) and idx.size <= 202
    assert animate.trail_samples(7, 7).tolist() == [7]


def test_html_frames_equal_plotly_validated_frames(result):
    fast = html.replay_dict(result, fps=FPS)
    validated = html.replay_figure(result, fps=FPS).to_dict()
    assert len(fast["frames"]) == animate.replay_scene(result, fps=FPS).n_frames
    dump = lambda frames: json.dumps(frames, sort_keys=True)  # noqa: E731
    assert dump(fast["frames"]) == dump(validated["frames"])
    assert dump(fast["data"]) == dump(validated["data"])
