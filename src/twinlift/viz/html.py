"""Self-contained HTML 3-D replay of a run (plotly): play/pause, a time slider, a readout.

The file embeds plotly.js (no CDN, no MathJax, no other network access), so it opens offline
in any browser with WebGL. It shows what the GIF shows (:mod:`twinlift.viz.animate`, same
geometry): the rod, the cables coloured by tension, both quadrotors (arms, rotor discs in the
body plane of ``R_j``, thrust axis), the desired path and rod, and trails; the readout gives
the time, ``|e_x|``, ``|e_qr|``, ``|e_q1|``, ``|e_q2|`` and the tensions of the frame shown.
Works on a duck-typed result (see :mod:`twinlift.viz.animate` for the attributes read).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .animate import (
    DISC_POINTS,
    MAX_FRAMES,
    QUAD_COLORS,
    ROD_COLOR,
    ROTORS,
    TRAIL_SECONDS,
    ReplayScene,
    replay_scene,
)
from .plots import BLUE, RED

__all__ = ["DIV_ID", "replay_dict", "replay_figure", "write_html"]

#: id of the plot's <div> in the page (a stable hook for scripts and tests)
DIV_ID = "twinlift-replay"
#: points of each trail drawn per frame (the trail is decimated to this)
TRAIL_POINTS = 60
#: points of the (static) desired path
PATH_POINTS = 1500
_DIGITS = 4  # positions rounded to 0.1 mm: the page stays small


def _xyz(points: np.ndarray) -> dict[str, list]:
    """``x, y, z`` lists of (k, 3) points (NaN rows become gaps, ``None``)."""
    p = np.round(np.asarray(points, dtype=float).reshape(-1, 3), _DIGITS)
    out: dict[str, list] = {}
    for c, name in enumerate("xyz"):
        out[name] = [None if not np.isfinite(v) else float(v) for v in p[:, c]]
    return out


def _gap() -> np.ndarray:
    return np.full((1, 3), np.nan)


def _trail(path: np.ndarray, start: int, stop: int) -> np.ndarray:
    stride = max(1, (stop - start) // TRAIL_POINTS)
    idx = np.arange(start, stop + 1, stride)
    if idx.size == 0 or idx[-1] != stop:
        idx = np.append(idx, stop)
    return path[idx]


def _quad_lines(scene: ReplayScene, k: int, j: int) -> np.ndarray:
    """Arms (two diagonals), thrust axis and rotor rims of quadrotor j, gaps between."""
    q, a = scene.quads[k, j], scene.arms[k, j]
    pieces = [np.array([a[0], q, a[2]]), _gap(), np.array([a[1], q, a[3]]), _gap(),
              np.array([q, q + 0.6 * scene.arm_length * scene.frames[k, j][:, 2]])]
    for r in range(ROTORS):
        pieces += [_gap(), scene.discs[k, j, r]]
    return np.concatenate(pieces)


def _disc_mesh_vertices(scene: ReplayScene, k: int, j: int) -> np.ndarray:
    """Vertices of the rotor discs of quadrotor j: per rotor its centre, then its rim."""
    return np.concatenate([np.vstack([scene.arms[k, j, r], scene.discs[k, j, r]])
                           for r in range(ROTORS)])


def _disc_mesh_faces() -> tuple[list[int], list[int], list[int]]:
    i, j, k = [], [], []
    per = DISC_POINTS + 1
    for r in range(ROTORS):
        centre = r * per
        for p in range(DISC_POINTS - 1):
            i.append(centre)
            j.append(centre + 1 + p)
            k.append(centre + 2 + p)
    return i, j, k


def _frame_traces(scene: ReplayScene, k: int) -> list[dict]:
    """The dynamic traces of frame k, in the order of :data:`_DYNAMIC`."""
    i = int(scene.indices[k])
    start = scene.trail_start(k)
    traces = [
        _xyz(scene.desired_rod[k]),
        _xyz(_trail(scene.centre, start, i)),
        *(_xyz(_trail(scene.quad_paths[:, j], start, i)) for j in range(2)),
    ]
    for j in range(2):
        cable = _xyz(np.stack([scene.quads[k, j], scene.rod[k, j]]))
        cable["line"] = {"color": [float(scene.tensions[k, j])] * 2}
        traces.append(cable)
    traces.append(_xyz(scene.rod[k]))
    traces += [_xyz(_quad_lines(scene, k, j)) for j in range(2)]
    traces += [_xyz(_disc_mesh_vertices(scene, k, j)) for j in range(2)]
    return traces


def _annotation(text: str) -> dict:
    return {"text": text, "xref": "paper", "yref": "paper", "x": 0.0, "y": 1.0,
            "xanchor": "left", "yanchor": "bottom", "showarrow": False, "align": "left",
            "font": {"family": "DejaVu Sans Mono, Menlo, Consolas, monospace", "size": 13},
            "name": "readout"}


def replay_figure(result: Any, *, speed: float = 1.0, fps: float = 15.0,
                  max_frames: int = MAX_FRAMES):
    """The plotly ``Figure`` of the replay (frames, slider, play/pause, readout)."""
    import plotly.graph_objects as go

    return go.Figure(replay_dict(result, speed=speed, fps=fps, max_frames=max_frames))


def replay_dict(result: Any, *, speed: float = 1.0, fps: float = 15.0,
                max_frames: int = MAX_FRAMES) -> dict:
    """The replay as a plotly figure dict (``data``, ``layout``, ``frames``).

    The static traces and the layout go through plotly's validation; the frames (the bulk:
    hundreds of them) are plain dicts of the same traces' ``x, y, z`` (and cable colours).
    Validating them with ``go.Frame`` took a minute for a 20-s run and changes nothing.
    """
    import plotly.graph_objects as go

    scene = replay_scene(result, speed=speed, fps=fps, max_frames=max_frames)
    lo, hi = scene.tension_range
    first = _frame_traces(scene, 0)
    line = dict  # readability below
    data = [
        go.Scatter3d(**_xyz(scene.path[::max(1, len(scene.path) // PATH_POINTS)]),
                     mode="lines", name="desired path", opacity=0.75,
                     line=line(color=RED, width=3), hoverinfo="skip"),
        go.Scatter3d(**first[0], mode="lines", name="desired rod",
                     line=line(color=RED, width=5, dash="dot"), hoverinfo="skip"),
        go.Scatter3d(**first[1], mode="lines", name=f"rod-centre trail ({TRAIL_SECONDS:g} s)",
                     line=line(color=BLUE, width=4), hoverinfo="skip"),
        *(go.Scatter3d(**first[2 + j], mode="lines", name=f"quadrotor {j + 1} trail",
                       line=line(color=QUAD_COLORS[j], width=2), opacity=0.6, hoverinfo="skip",
                       showlegend=False) for j in range(2)),
        *(go.Scatter3d(x=first[4 + j]["x"], y=first[4 + j]["y"], z=first[4 + j]["z"],
                       mode="lines", name="cables (colour: tension)",
                       line=line(color=first[4 + j]["line"]["color"], colorscale="Viridis",
                                 cmin=lo, cmax=hi, width=7, showscale=(j == 0),
                                 colorbar={"title": {"text": "tension [N]"}, "len": 0.6,
                                           "thickness": 14}),
                       hoverinfo="skip", showlegend=(j == 0))
          for j in range(2)),
        go.Scatter3d(**first[6], mode="lines+markers", name="rod",
                     line=line(color=ROD_COLOR, width=11), marker={"size": 4, "color": ROD_COLOR},
                     hoverinfo="skip"),
        *(go.Scatter3d(**first[7 + j], mode="lines", name=f"quadrotor {j + 1}",
                       line=line(color=QUAD_COLORS[j], width=4), hoverinfo="skip")
          for j in range(2)),
        *(go.Mesh3d(**first[9 + j], **dict(zip("ijk", _disc_mesh_faces(), strict=True)),
                    color=QUAD_COLORS[j], opacity=0.45, flatshading=True, hoverinfo="skip",
                    showlegend=False, name=f"rotors {j + 1}")
          for j in range(2)),
    ]
    dynamic = list(range(1, len(data)))
    frames = []
    for k in range(scene.n_frames):
        traces = _frame_traces(scene, k)
        typed = [{"type": data[n].type, **t} for n, t in zip(dynamic, traces, strict=True)]
        frames.append({"name": f"f{k}", "data": typed, "traces": dynamic,
                       "layout": {"annotations": [_annotation(scene.readout[k])]}})
    duration = 1000.0 / scene.fps
    steps = [{"method": "animate", "label": f"{scene.t[k]:.2f}",
              "args": [[f"f{k}"], {"mode": "immediate", "frame": {"duration": 0, "redraw": True},
                                   "transition": {"duration": 0}}]}
             for k in range(scene.n_frames)]
    lim = scene.limits
    span = lim[:, 1] - lim[:, 0]
    aspect = 1.45 * span / span.max()  # plotly's unit box is small beside the camera distance
    axis = {"showbackground": True, "backgroundcolor": "rgb(246,246,246)",
            "gridcolor": "rgb(215,215,215)", "zerolinecolor": "rgb(190,190,190)"}
    layout = go.Layout(
        title={"text": scene.title, "x": 0.01, "y": 0.985, "font": {"size": 16}},
        annotations=[_annotation(scene.readout[0])],
        margin={"l": 10, "r": 10, "t": 80, "b": 10},
        legend={"x": 0.0, "y": 0.93, "bgcolor": "rgba(255,255,255,0.7)"},
        scene={"xaxis": {**axis, "range": list(lim[0]), "title": {"text": "x [m]"}},
               "yaxis": {**axis, "range": list(lim[1]), "title": {"text": "y [m]"}},
               "zaxis": {**axis, "range": list(lim[2]), "title": {"text": "z [m]"}},
               "aspectmode": "manual",
               "aspectratio": dict(zip("xyz", map(float, aspect), strict=True)),
               "camera": {"eye": {"x": 1.15, "y": -1.45, "z": 0.8}},
               "uirevision": "keep"},
        uirevision="keep",
        updatemenus=[{
            "type": "buttons", "direction": "left", "x": 0.0, "y": 0.0, "xanchor": "left",
            "yanchor": "top", "pad": {"t": 30, "r": 10}, "showactive": False,
            "buttons": [
                {"label": "▶ Play", "method": "animate",
                 "args": [None, {"frame": {"duration": duration, "redraw": True},
                                 "fromcurrent": True, "transition": {"duration": 0},
                                 "mode": "immediate"}]},
                {"label": "❚❚ Pause", "method": "animate",
                 "args": [[None], {"frame": {"duration": 0, "redraw": False},
                                   "mode": "immediate", "transition": {"duration": 0}}]},
            ]}],
        sliders=[{"active": 0, "x": 0.16, "len": 0.84, "y": 0.0, "yanchor": "top",
                  "pad": {"t": 20}, "steps": steps,
                  "currentvalue": {"prefix": "t = ", "suffix": " s", "font": {"size": 13}}}],
    )
    return {**go.Figure(data=data, layout=layout).to_dict(), "frames": frames}


def write_html(result: Any, path: str | Path, *, speed: float = 1.0, fps: float = 15.0,
               max_frames: int = MAX_FRAMES) -> Path:
    """Write the replay as one self-contained HTML file (plotly.js inline); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    import plotly.io as pio

    fig = replay_dict(result, speed=speed, fps=fps, max_frames=max_frames)
    pio.write_html(fig, str(path), include_plotlyjs=True, include_mathjax=False,
                   full_html=True, auto_play=False, div_id=DIV_ID, validate=False,
                   config={"displaylogo": False, "responsive": True,
                           "toImageButtonOptions": {"filename": "twinlift-replay"}})
    return path
