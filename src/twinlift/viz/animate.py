"""Animations of a run: the rod, the cables coloured by tension, the two quadrotors, the desired
path and a trail, as a GIF (matplotlib + Pillow, always available) or an MP4 (where ffmpeg is).

The scene geometry (:func:`replay_scene`) is shared with the HTML replay
(:mod:`twinlift.viz.html`). Like :mod:`twinlift.viz.plots`, everything here works on a
duck-typed result (nothing is imported from the rest of twinlift)::

    result.t                  (n,)          s
    result.states["x_r"]      (n, 3)        m      rod centre
    result.states["q_r"]      (n, 3)        1      rod direction, endpoint 1 -> 2
    result.quad_positions     (n, 2, 3)     m
    result.inputs             (n, 2, 3)     N      thrust forces u_j (inertial frame)
    result.tensions           (n, 2)        N
    result.errors             mapping of (n,) error norms (e_x, e_qr, e_q1, e_q2, ...)
    result.reference          mapping: "x_d" (n, 3) m, "q_r_d" (n, 3)
    result.scenario.params    .L_r (half rod length, m), .L_c (cable length, m)
    result.scenario.name      str
    result.attitudes          optional (n, 2, 3, 3) R_j (columns: body axes in the inertial frame)

Without attitudes the body z axis of quadrotor j is drawn along its thrust ``u_j`` (and its x
axis towards the heading e1, as the attitude layer's ``R_jd`` of ``docs/equations.md`` §5).

Frames are decimated in time: frame k shows the sample nearest ``t_0 + k·speed/fps``, at most
``max_frames`` frames (the frame rate is lowered to fit, never the playback speed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib as mpl
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from .plots import BLUE, GOLD, GREEN, RED

__all__ = ["FfmpegMissingError", "ReplayScene", "body_frames", "ffmpeg_available",
           "frame_indices", "replay_scene", "trail_samples", "write_animation", "write_gif",
           "write_mp4"]

#: frames beyond which the frame rate is lowered (GIF size and rendering time stay modest)
MAX_FRAMES = 400
#: seconds of rod-centre and quadrotor trail shown behind the current position
TRAIL_SECONDS = 4.0
#: at most this many points per trail in a frame (a 4-s trail has 2,000 samples at dt = 2 ms)
TRAIL_POINTS = 200
#: colour map of the cable tension
TENSION_CMAP = "viridis"
ROD_COLOR = "#222222"
QUAD_COLORS = (GREEN, GOLD)
ROTORS = 4
DISC_POINTS = 24


class FfmpegMissingError(RuntimeError):
    """MP4 was asked for but ffmpeg is not installed."""


def ffmpeg_available() -> bool:
    """Whether matplotlib finds an ffmpeg executable (``animation.ffmpeg_path``)."""
    from matplotlib.animation import FFMpegWriter

    return bool(FFMpegWriter.isAvailable())


def frame_indices(t: np.ndarray, speed: float = 1.0, fps: float = 20.0,
                  max_frames: int = MAX_FRAMES) -> tuple[np.ndarray, float]:
    """Sample indices of the frames and the frame rate used: ``(indices (m,), fps)``.

    Frame k is at simulated time ``t_0 + k·speed/fps`` (the last one at or before ``t_end``;
    the final sample is added when it falls between two frames), shown for ``1/fps`` s, so the
    animation plays at ``speed`` × real time. More than ``max_frames`` frames, or more frames
    than samples (``fps/speed`` above the sampling rate), lowers the frame rate to fit.
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    if not (speed > 0 and fps > 0 and max_frames >= 1):
        raise ValueError(f"speed = {speed}, fps = {fps}, max_frames = {max_frames}: "
                         "all must be > 0")
    if t.size == 0:
        raise ValueError("the run has no samples to show")
    span = float(t[-1] - t[0])
    if t.size == 1 or span <= 0.0:
        return np.array([0]), float(fps)
    sample_rate = (t.size - 1) / span  # no more frames than samples: each frame is new
    if fps / speed > sample_rate:
        fps = speed * sample_rate
    n = int(math.floor(span * fps / speed + 1e-9)) + 1
    if n > max_frames:
        fps = (max_frames - 1) * speed / span
        n = max_frames
    times = t[0] + np.arange(n) * speed / fps
    idx = np.clip(np.searchsorted(t, times), 0, t.size - 1)
    before = np.clip(idx - 1, 0, t.size - 1)
    idx = np.where(np.abs(t[before] - times) <= np.abs(t[idx] - times), before, idx)
    if idx[-1] != t.size - 1 and n < max_frames:
        idx = np.append(idx, t.size - 1)
    return np.unique(idx).astype(int), float(fps)


def trail_samples(start: int, stop: int, points: int = TRAIL_POINTS) -> np.ndarray:
    """Sample indices of a trail from ``start`` to ``stop`` (both included), at most about
    ``points`` of them, evenly strided; ``stop`` is always the last one (the current sample)."""
    stride = max(1, (stop - start) // max(points - 1, 1))
    idx = np.arange(start, stop + 1, stride)
    if idx.size == 0 or idx[-1] != stop:
        idx = np.append(idx, stop)
    return idx


# --------------------------------------------------------------------------- geometry


def _unit_rows(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def body_frames(result: Any, idx: np.ndarray) -> np.ndarray:
    """``R_j`` at the samples ``idx``: (m, 2, 3, 3), columns b1, b2, b3.

    From ``result.attitudes`` when the run has them; else ``b3 = u_j/|u_j|`` and
    ``b1 ∝ −hat(b3)² e1`` (the heading e1, as ``R_jd`` of ``docs/equations.md`` §5), falling back to
    e2 where the thrust is horizontal along e1 and to e3 where the thrust is zero.
    """
    attitudes = getattr(result, "attitudes", None)
    if attitudes is not None:
        return np.asarray(attitudes, dtype=float)[idx]
    u = np.asarray(result.inputs, dtype=float)[idx]  # (m, 2, 3)
    norm = np.linalg.norm(u, axis=-1, keepdims=True)
    b3 = np.where(norm > 1e-9, u / np.where(norm > 0, norm, 1.0), np.array([0.0, 0.0, 1.0]))
    heading = np.broadcast_to(np.array([1.0, 0.0, 0.0]), b3.shape).copy()
    b2 = np.cross(b3, heading)
    small = np.linalg.norm(b2, axis=-1) < 1e-6
    b2[small] = np.cross(b3[small], np.array([0.0, 1.0, 0.0]))
    b2 = _unit_rows(b2)
    b1 = np.cross(b2, b3)
    return np.stack([b1, b2, b3], axis=-1)


@dataclass(frozen=True)
class ReplayScene:
    """Everything drawn, per frame (m frames) — positions in m, tensions in N.

    ``rod`` (m, 2, 3) endpoints p_1, p_2; ``quads`` (m, 2, 3); ``frames`` (m, 2, 3, 3) R_j;
    ``arms`` (m, 2, 4, 3) rotor centres; ``discs`` (m, 2, 4, DISC_POINTS, 3) rotor rims;
    ``tensions`` (m, 2); ``desired_rod`` (m, 2, 3); ``t`` (m,); ``indices`` (m,) into the run;
    ``path`` (n, 3) desired centre path; ``centre`` (n, 3) rod-centre path (for trails);
    ``quad_paths`` (n, 2, 3); ``readout`` list of m strings; ``limits`` (3, 2) axis limits;
    ``tension_range`` (lo, hi); ``fps`` frames per second; ``title``.
    """

    t: np.ndarray
    indices: np.ndarray
    rod: np.ndarray
    desired_rod: np.ndarray
    quads: np.ndarray
    frames: np.ndarray
    arms: np.ndarray
    discs: np.ndarray
    tensions: np.ndarray
    path: np.ndarray
    centre: np.ndarray
    quad_paths: np.ndarray
    sample_t: np.ndarray
    readout: list[str]
    limits: np.ndarray
    tension_range: tuple[float, float]
    fps: float
    speed: float
    arm_length: float
    title: str

    @property
    def n_frames(self) -> int:
        return int(self.t.size)

    def trail_start(self, k: int, seconds: float = TRAIL_SECONDS) -> int:
        """Index into the run where the trail of frame k starts."""
        return int(np.searchsorted(self.sample_t, self.t[k] - seconds))


_READOUT_KEYS = (("e_x", "m"), ("e_qr", ""), ("e_q1", ""), ("e_q2", ""))


def _readout(result: Any, i: int, t: float) -> str:
    errors = getattr(result, "errors", {}) or {}
    parts = [f"t = {t:6.2f} s"]
    for key, unit in _READOUT_KEYS:
        if key in errors:
            parts.append(f"|{key}| = {float(np.asarray(errors[key])[i]):.2e}" +
                         (f" {unit}" if unit else ""))
    tension = np.asarray(result.tensions, dtype=float)[i]
    parts.append(f"T1 = {tension[0]:.2f} N, T2 = {tension[1]:.2f} N")
    return "   ".join(parts)


def _limits(points: list[np.ndarray], pad: float) -> np.ndarray:
    allp = np.concatenate([p.reshape(-1, 3) for p in points if p.size])
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    lo, hi = allp.min(axis=0) - pad, allp.max(axis=0) + pad
    span = hi - lo
    floor = 0.25 * span.max()  # a flat path must not collapse an axis
    grow = np.maximum(floor - span, 0.0) / 2
    return np.stack([lo - grow, hi + grow], axis=1)


def replay_scene(result: Any, *, speed: float = 1.0, fps: float = 20.0,
                 max_frames: int = MAX_FRAMES) -> ReplayScene:
    """The geometry of every frame of an animation of ``result`` (see :class:`ReplayScene`)."""
    t = np.asarray(result.t, dtype=float).reshape(-1)
    idx, fps_used = frame_indices(t, speed, fps, max_frames)
    states = result.states
    x_r = np.asarray(states["x_r"], dtype=float)
    q_r = _unit_rows(np.asarray(states["q_r"], dtype=float))
    params = result.scenario.params
    L_r, L_c = float(params.L_r), float(params.L_c)
    rod = np.stack([x_r - L_r * q_r, x_r + L_r * q_r], axis=1)[idx]
    ref = getattr(result, "reference", None) or {}
    path = np.asarray(ref["x_d"], dtype=float) if "x_d" in ref else np.empty((0, 3))
    if "x_d" in ref and "q_r_d" in ref:
        qd = _unit_rows(np.asarray(ref["q_r_d"], dtype=float))
        desired_rod = np.stack([path - L_r * qd, path + L_r * qd], axis=1)[idx]
    else:
        desired_rod = np.full_like(rod, np.nan)
    quad_paths = np.asarray(result.quad_positions, dtype=float)
    quads = quad_paths[idx]
    frames = body_frames(result, idx)
    arm_length = 0.17 * (L_r + L_c)
    rotor_radius = 0.42 * arm_length
    angles = np.pi / 4 + np.arange(ROTORS) * np.pi / 2  # "X" configuration
    b1, b2, b3 = frames[..., 0], frames[..., 1], frames[..., 2]  # (m, 2, 3)
    directions = (np.cos(angles)[None, None, :, None] * b1[:, :, None]
                  + np.sin(angles)[None, None, :, None] * b2[:, :, None])  # (m, 2, 4, 3)
    arms = quads[:, :, None] + arm_length * directions + 0.04 * arm_length * b3[:, :, None]
    phi = np.linspace(0.0, 2 * np.pi, DISC_POINTS)
    rim = (np.cos(phi)[:, None] * b1[:, :, None, None, :]
           + np.sin(phi)[:, None] * b2[:, :, None, None, :])  # (m, 2, 1, P, 3)
    discs = arms[:, :, :, None, :] + rotor_radius * rim
    tensions = np.asarray(result.tensions, dtype=float)
    finite_t = tensions[np.isfinite(tensions)]
    hi = float(finite_t.max()) if finite_t.size else 1.0
    lo = min(0.0, float(finite_t.min())) if finite_t.size else 0.0
    name = getattr(getattr(result, "scenario", None), "name", "") or ""
    return ReplayScene(
        t=t[idx], indices=idx, rod=rod, desired_rod=desired_rod, quads=quads, frames=frames,
        arms=arms, discs=discs, tensions=tensions[idx], path=path, centre=x_r,
        quad_paths=quad_paths, sample_t=t,
        readout=[_readout(result, int(i), float(t[i])) for i in idx],
        limits=_limits([rod, quads, discs, path], pad=0.1 * (L_r + L_c)),
        tension_range=(lo, hi if hi > lo else lo + 1.0), fps=fps_used, speed=float(speed),
        arm_length=arm_length, title=f"twinlift replay: {name}" if name else "twinlift replay")


# --------------------------------------------------------------------------- matplotlib


class _Artists:
    """The matplotlib artists of one animation and how a frame updates them."""

    def __init__(self, scene: ReplayScene, size: tuple[float, float], dpi: float,
                 elev: float, azim: float):
        self.scene = scene
        self.fig = Figure(figsize=size, dpi=dpi)
        FigureCanvasAgg(self.fig)
        fig = self.fig
        ax = fig.add_axes((-0.06, 0.06, 1.0, 0.87), projection="3d")
        self.ax = ax
        lim = scene.limits
        ax.set_xlim(*lim[0])
        ax.set_ylim(*lim[1])
        ax.set_zlim(*lim[2])
        ax.set_box_aspect(tuple((lim[:, 1] - lim[:, 0]) / (lim[:, 1] - lim[:, 0]).max()),
                          zoom=1.3)
        ax.view_init(elev=elev, azim=azim)
        ax.set_xlabel("x [m]", labelpad=-2)
        ax.set_ylabel("y [m]", labelpad=-2)
        ax.set_zlabel("z [m]", labelpad=-2)
        ax.tick_params(pad=-1, labelsize=7)
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.pane.set_facecolor((0.965, 0.965, 0.965, 1.0))
            axis.pane.set_edgecolor("0.8")
        if scene.path.size:
            ax.plot(*scene.path.T, color=RED, linestyle=(0, (5, 2.5)), linewidth=1.0, alpha=0.8,
                    label="desired path")
        nan3 = np.full((2, 3), np.nan)
        self.desired_rod, = ax.plot(*nan3.T, color=RED, linewidth=1.2, alpha=0.6,
                                    linestyle=(0, (2, 1.5)), label="desired rod")
        self.trail, = ax.plot(*nan3.T, color=BLUE, linewidth=1.4, label="rod-centre trail")
        self.quad_trails = [ax.plot(*nan3.T, color=c, linewidth=0.8, alpha=0.55)[0]
                            for c in QUAD_COLORS]
        self.norm = Normalize(*scene.tension_range)
        self.cmap = mpl.colormaps[TENSION_CMAP]
        self.cables = [ax.plot(*nan3.T, linewidth=2.2, solid_capstyle="round")[0]
                       for _ in range(2)]
        self.rod, = ax.plot(*nan3.T, color=ROD_COLOR, linewidth=4.0, solid_capstyle="round",
                            label="rod")
        self.ends, = ax.plot(*nan3.T, linestyle="none", marker="o", markersize=4,
                             color=ROD_COLOR)
        self.arms = [ax.plot(*nan3.T, color=c, linewidth=1.6)[0] for c in QUAD_COLORS]
        self.thrust = [ax.plot(*nan3.T, color=c, linewidth=1.0)[0] for c in QUAD_COLORS]
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        self.discs = []
        for c in QUAD_COLORS:
            coll = Poly3DCollection([np.zeros((3, 3))] * ROTORS, facecolors=c, alpha=0.45,
                                    edgecolors=c, linewidths=0.6)
            ax.add_collection3d(coll)
            self.discs.append(coll)
        from matplotlib.cm import ScalarMappable
        from matplotlib.lines import Line2D

        cax = fig.add_axes((0.915, 0.25, 0.018, 0.45))
        bar = fig.colorbar(ScalarMappable(self.norm, self.cmap), cax=cax)
        bar.set_label("cable tension [N]", fontsize=8)
        bar.ax.tick_params(labelsize=7)
        handles = [Line2D([], [], color=ROD_COLOR, linewidth=3, label="rod"),
                   Line2D([], [], color=RED, linestyle=(0, (5, 2.5)), label="desired path / rod"),
                   Line2D([], [], color=BLUE, label="rod-centre trail"),
                   Line2D([], [], color=GREEN, label="quadrotor 1"),
                   Line2D([], [], color=GOLD, label="quadrotor 2")]
        fig.legend(handles=handles, loc="lower left", fontsize=7, ncol=5, frameon=False,
                   bbox_to_anchor=(0.01, 0.0), handlelength=1.8, columnspacing=1.0)
        fig.text(0.01, 0.975, scene.title, fontsize=10, va="top", weight="bold")
        self.text = fig.text(0.01, 0.93, "", fontsize=7.5, va="top", family="monospace")

    def moving_lines(self) -> list:
        """The lines that change from frame to frame, in the order they were added."""
        return [self.desired_rod, self.trail, *self.quad_trails, *self.cables, self.rod,
                self.ends, *self.arms, *self.thrust]

    def update(self, k: int) -> None:
        s = self.scene
        i = s.indices[k]
        trail = trail_samples(s.trail_start(k), int(i))
        self.trail.set_data_3d(*s.centre[trail].T)
        for j in range(2):
            self.quad_trails[j].set_data_3d(*s.quad_paths[trail, j].T)
            cable = np.stack([s.quads[k, j], s.rod[k, j]])
            self.cables[j].set_data_3d(*cable.T)
            self.cables[j].set_color(self.cmap(self.norm(s.tensions[k, j])))
            a = s.arms[k, j]
            q = s.quads[k, j]
            arms = np.array([a[0], q, a[2], [np.nan] * 3, a[1], q, a[3]])
            self.arms[j].set_data_3d(*arms.T)
            up = np.stack([q, q + 0.6 * s.arm_length * s.frames[k, j][:, 2]])
            self.thrust[j].set_data_3d(*up.T)
            self.discs[j].set_verts(list(s.discs[k, j]))
        self.rod.set_data_3d(*s.rod[k].T)
        self.ends.set_data_3d(*s.rod[k].T)
        self.desired_rod.set_data_3d(*s.desired_rod[k].T)
        self.text.set_text(s.readout[k].replace("   T1", "\nT1"))


def _write(result: Any, path: str | Path, writer_factory, *, speed: float, fps: float,
           max_frames: int, size: tuple[float, float], dpi: float, elev: float,
           azim: float) -> Path:
    """Write through a matplotlib movie writer (every frame redrawn in full; used for MP4)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    scene = replay_scene(result, speed=speed, fps=fps, max_frames=max_frames)
    artists = _Artists(scene, size, dpi, elev, azim)
    writer = writer_factory(scene.fps)
    try:
        with writer.saving(artists.fig, str(path), dpi):
            for k in range(scene.n_frames):
                artists.update(k)
                writer.grab_frame()
    finally:
        artists.fig.clear()
    return path


def _blit_frames(artists: _Artists):
    """The frames of an animation as RGB ``PIL.Image`` s, drawn by blitting.

    The static part (panes, ticks, labels, desired path, colour bar, legend, title) is rendered
    once; each frame restores it and draws only the moving artists, in the order a full redraw
    uses (lines in the order they were added, then the rotor discs far to near, then the
    readout, which Pillow writes). A full 3-D redraw per frame made a 20-s GIF take a minute.
    """
    from PIL import Image

    fig, ax, canvas = artists.fig, artists.ax, artists.fig.canvas
    lines = artists.moving_lines()
    for a in (*lines, *artists.discs, artists.text):
        a.set_animated(True)
    canvas.draw()  # animated artists are left out: this is the background
    background = canvas.copy_from_bbox(fig.bbox)
    renderer = canvas.get_renderer()
    width, height = canvas.get_width_height()
    readout = _readout_drawer(artists.text, renderer, height)
    for k in range(artists.scene.n_frames):
        artists.update(k)
        canvas.restore_region(background)
        for line in lines:
            ax.draw_artist(line)  # Line3D projects with the axes' matrix of the first draw
        for disc in sorted(artists.discs, key=lambda d: d.do_3d_projection(), reverse=True):
            disc.draw(renderer)
        rgba = bytes(canvas.buffer_rgba())
        frame = Image.frombuffer("RGBA", (width, height), rgba, "raw", "RGBA", 0, 1)
        yield readout(frame.convert("RGB"), artists.text.get_text())


def _readout_drawer(text: Any, renderer: Any, height: int):
    """A function ``(image, string) -> image`` writing ``string`` where ``text`` would be.

    Pillow draws the per-frame readout: matplotlib's Agg text is the slowest part of a frame.
    Same font file, colour and position as the ``text`` artist; the size is matched to the
    width Agg gives the same string (``height``: image height, px).
    """
    from matplotlib.font_manager import findfont
    from PIL import ImageDraw, ImageFont

    prop = text.get_fontproperties()
    sample = "t =  10.00 s   |e_x| = 1.05e-05 m"
    agg_width = renderer.get_text_width_height_descent(sample, prop, ismath=False)[0]
    file = findfont(prop)
    nominal = text.get_fontsize() * renderer.dpi / 72.0
    size = nominal * agg_width / ImageFont.truetype(file, size=nominal).getlength(sample)
    font = ImageFont.truetype(file, size=size)
    x_frac, y_frac = text.get_position()

    def draw(image, string: str):
        xy = (x_frac * image.width, (1.0 - y_frac) * height)
        ImageDraw.Draw(image).multiline_text(xy, string, fill=text.get_color(), font=font,
                                             spacing=0.2 * size, anchor="la")
        return image

    return draw


def _save_gif(frames, path: Path, fps: float) -> None:
    """Save RGB frames as a looping GIF, all mapped to one palette (that of the first frame).

    The first frame holds the colour bar, so its palette has the tension colours of every later
    cable; one palette for all frames keeps the file small and is 40x faster than the adaptive
    palette per frame that matplotlib's PillowWriter asks for. The first frame goes through
    the same (slightly approximate) mapping as the others, so a steady colour such as the white
    background is the same in every frame and the loop does not flicker.
    """
    from PIL import Image

    frames = iter(frames)
    first = next(frames)
    palette = first.quantize(colors=256, method=Image.Quantize.MAXCOVERAGE,
                             dither=Image.Dither.NONE)
    mapped = [f.quantize(palette=palette, dither=Image.Dither.NONE)
              for f in (first, *frames)]
    mapped[0].save(path, save_all=True, append_images=mapped[1:], duration=1000.0 / fps,
                   loop=0, optimize=False)


def write_gif(result: Any, path: str | Path, *, speed: float = 1.0, fps: float = 12.0,
              max_frames: int = MAX_FRAMES, size: tuple[float, float] = (7.2, 5.4),
              dpi: float = 90, elev: float = 24.0, azim: float = -58.0) -> Path:
    """Write an animated GIF of the run (matplotlib rendering, Pillow encoding); returns the path.

    It has ``len(frame_indices(result.t, speed, fps, max_frames)[0])`` frames.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    scene = replay_scene(result, speed=speed, fps=fps, max_frames=max_frames)
    artists = _Artists(scene, size, dpi, elev, azim)
    try:
        _save_gif(_blit_frames(artists), path, scene.fps)
    finally:
        artists.fig.clear()
    return path


def write_mp4(result: Any, path: str | Path, *, speed: float = 1.0, fps: float = 30.0,
              max_frames: int = 2 * MAX_FRAMES, size: tuple[float, float] = (8.0, 6.0),
              dpi: float = 100, elev: float = 24.0, azim: float = -58.0) -> Path:
    """Write an H.264 MP4 of the run through ffmpeg; :class:`FfmpegMissingError` without it."""
    from matplotlib.animation import FFMpegWriter

    if not ffmpeg_available():
        raise FfmpegMissingError(
            "ffmpeg is not installed, so no MP4 can be written (install it, e.g. "
            "`apt-get install ffmpeg`); a GIF (--gif) and the HTML replay (--html) need nothing "
            "extra")
    return _write(result, path,
                  lambda f: FFMpegWriter(fps=f, codec="libx264",
                                         extra_args=["-pix_fmt", "yuv420p"]),
                  speed=speed, fps=fps, max_frames=max_frames, size=size, dpi=dpi, elev=elev,
                  azim=azim)


def write_animation(result: Any, path: str | Path, **options: Any) -> Path:
    """:func:`write_gif` or :func:`write_mp4`, chosen by the suffix of ``path``."""
    suffix = Path(path).suffix.lower()
    if suffix == ".gif":
        return write_gif(result, path, **options)
    if suffix == ".mp4":
        return write_mp4(result, path, **options)
    raise ValueError(f"{path}: an animation is written as .gif or .mp4")
