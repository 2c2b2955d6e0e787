"""Animation, HTML 3-D replay, CSV export and the `view` / `export` commands.

The HTML replay is opened in headless Chromium (Debian's ``chromium``; CI installs it, see
``.ci/run``): a test-only copy of the page carries a probe script that records every JavaScript
error (``window.onerror``, unhandled rejections, ``console.error``), drives the slider and the
Play button, and writes what it saw into the DOM, which ``--dump-dom`` returns. All network
access is refused (``--host-resolver-rules``), so the page must be self-contained.
"""

from __future__ import annotations

import argparse
import csv
import json
import re
import shutil
import subprocess
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from PIL import Image

import twinlift as tl
from twinlift.cli.view import add_export_parser, add_view_parser, cmd_export, cmd_view
from twinlift.export import export_csv
from twinlift.reference import CsvAttitude, CsvPosition
from twinlift.viz import animate, html

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="headless Chromium not installed (Debian: apt-get install chromium; "
    "CI installs it in .ci/run)")

DURATION = 2.0
FPS = 8.0


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A 2-s paper run and its archive."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        result = tl.simulate(tl.Scenario.preset("paper"), duration=DURATION)
    path = result.save(tmp_path_factory.mktemp("run") / "run.h5")
    return result, path


@pytest.fixture(scope="module")
def page(run, tmp_path_factory):
    result, _ = run
    path = html.write_html(result, tmp_path_factory.mktemp("html") / "replay.html", fps=FPS)
    return path, animate.replay_scene(result, fps=FPS)


# --------------------------------------------------------------------------- frames, geometry


def test_frame_indices_follow_speed_and_fps():
    t = np.arange(0.0, 10.0 + 1e-9, 0.002)
    idx, fps = animate.frame_indices(t, speed=1.0, fps=10.0)
    assert fps == 10.0 and idx.size == 101
    np.testing.assert_allclose(t[idx], np.arange(101) * 0.1, atol=1e-9)
    idx, _ = animate.frame_indices(t, speed=2.0, fps=10.0)
    assert idx.size == 51 and t[idx[-1]] == pytest.approx(10.0)
    idx, fps = animate.frame_indices(t, speed=1.0, fps=30.0, max_frames=50)  # decimated
    assert idx.size == 50 and fps == pytest.approx(49 / 10.0) and idx[-1] == t.size - 1
    idx, _ = animate.frame_indices(t[:1007], speed=1.0, fps=10.0)  # t_end = 2.012: end added
    assert idx[-1] == 1006 and idx.size == 22
    assert animate.frame_indices(t[:1], 1.0, 10.0)[0].tolist() == [0]
    coarse = np.arange(0.0, 1.0 + 1e-9, 0.1)  # fewer samples than frames asked for
    idx, fps = animate.frame_indices(coarse, speed=1.0, fps=30.0)
    assert fps == pytest.approx(10.0) and idx.tolist() == list(range(11))
    with pytest.raises(ValueError, match="must be > 0"):
        animate.frame_indices(t, speed=0.0)


def _disc_normals(scene):
    rim = scene.discs - scene.arms[:, :, :, None, :]
    return np.cross(rim[..., 1, :], rim[..., 6, :])  # two rim radii span the disc's plane


def test_without_attitudes_the_body_z_axis_is_along_the_thrust(run):
    result, _ = run
    assert getattr(result, "attitudes", None) is None
    scene = animate.replay_scene(result, fps=FPS)
    u = result.inputs[scene.indices]
    b3 = scene.frames[..., 2]
    np.testing.assert_allclose(b3, u / np.linalg.norm(u, axis=-1, keepdims=True), atol=1e-12)
    R = scene.frames
    np.testing.assert_allclose(np.einsum("mjki,mjkl->mjil", R, R),
                               np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    assert np.all(np.linalg.det(R) > 0.999999)
    # the rotor discs lie in the body plane: their normals are along b3
    normals = _disc_normals(scene)
    cosines = np.einsum("mjri,mji->mjr", normals, b3) / np.linalg.norm(normals, axis=-1)
    np.testing.assert_allclose(np.abs(cosines), 1.0, atol=1e-9)
    # cables join the quadrotors to the rod ends: length L_c
    lengths = np.linalg.norm(scene.rod - scene.quads, axis=-1)
    np.testing.assert_allclose(lengths, result.scenario.params.L_c, rtol=1e-9)


def test_attitudes_orient_the_rotor_discs_when_the_run_has_them(run, tmp_path):
    result, _ = run
    n = result.t.size
    angle = np.linspace(0.0, 1.0, n)
    tilt = np.zeros((n, 2, 3, 3))  # R_j = rotation about e1 by angle (j = 1), −angle (j = 2)
    for j, sign in ((0, 1.0), (1, -1.0)):
        c, s = np.cos(sign * angle), np.sin(sign * angle)
        tilt[:, j] = np.stack([np.stack([np.ones(n), 0 * c, 0 * c], -1),
                               np.stack([0 * c, c, -s], -1), np.stack([0 * c, s, c], -1)], -2)
    fake = SimpleNamespace(t=result.t, states=result.states, quad_positions=result.quad_positions,
                           inputs=result.inputs, tensions=result.tensions, errors=result.errors,
                           reference=result.reference, scenario=result.scenario, attitudes=tilt)
    scene = animate.replay_scene(fake, fps=FPS)
    np.testing.assert_array_equal(scene.frames, tilt[scene.indices])
    normals = _disc_normals(scene)
    b3 = tilt[scene.indices][..., 2]
    cosines = np.einsum("mjri,mji->mjr", normals, b3) / np.linalg.norm(normals, axis=-1)
    np.testing.assert_allclose(np.abs(cosines), 1.0, atol=1e-9)
    # and the GIF renders from such a result too
    path = animate.write_gif(fake, tmp_path / "attitudes.gif", fps=2.0)
    assert Image.open(path).n_frames == animate.frame_indices(result.t, 1.0, 2.0)[0].size


# --------------------------------------------------------------------------- GIF, MP4


def test_gif_has_the_expected_frames(run, tmp_path):
    result, _ = run
    path = animate.write_gif(result, tmp_path / "run.gif", fps=FPS)
    expected = animate.frame_indices(result.t, 1.0, FPS)[0].size
    assert expected == int(DURATION * FPS) + 1
    with Image.open(path) as im:
        assert im.n_frames == expected
        assert im.info["duration"] == pytest.approx(1000 / FPS, abs=10)
        frames = []
        for k in (0, expected - 1):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB"), dtype=float))
    first, last = frames
    assert first.std() > 20  # not a blank frame
    assert np.abs(first - last).mean() > 0.5  # the scene moves
    # the cables are drawn in the tension colour map, the quadrotors in their colours
    for colour in ("#2ca02c", "#e0a800"):
        rgb = np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)])
        assert (np.abs(last - rgb).max(axis=2) < 30).sum() > 30, colour


def test_mp4_is_written_where_ffmpeg_exists(run, tmp_path):
    result, _ = run
    if not animate.ffmpeg_available():
        with pytest.raises(animate.FfmpegMissingError, match="ffmpeg is not installed"):
            animate.write_mp4(result, tmp_path / "run.mp4")
        pytest.skip("ffmpeg not installed: checked that write_mp4 says so")
    path = animate.write_mp4(result, tmp_path / "run.mp4", fps=FPS, size=(4.0, 3.0), dpi=80)
    assert path.stat().st_size > 10_000 and path.read_bytes()[4:8] == b"ftyp"


# --------------------------------------------------------------------------- HTML


def test_html_is_self_contained(page):
    path, scene = page
    text = path.read_text()
    assert not re.search(r"<script[^>]*\bsrc=", text), "a script is loaded from elsewhere"
    assert not re.search(r"<link[^>]*\bhref=", text)
    assert "plotly.js v" in text  # the library itself is inline
    assert text.count('"name":"f') == scene.n_frames or text.count('"name": "f') == scene.n_frames
    assert f'id="{html.DIV_ID}"' in text


_PROBE = """<script>
(function () {
  var probe = {errors: [], warnings: []};
  window.addEventListener('error', function (e) {
    probe.errors.push('error: ' + (e.message || (e.target && (e.target.src || e.target.href)) ||
                      e.type));
  }, true);
  window.addEventListener('unhandledrejection', function (e) {
    probe.errors.push('unhandled rejection: ' + e.reason);
  });
  ['error', 'warn'].forEach(function (level) {
    var original = console[level];
    console[level] = function () {
      var text = Array.prototype.map.call(arguments, String).join(' ');
      (level === 'error' ? probe.errors : probe.warnings).push('console.' + level + ': ' + text);
      return original.apply(console, arguments);
    };
  });
  function report() {
    probe.resources = performance.getEntriesByType('resource').map(function (r) {
      return r.name; });
    var pre = document.createElement('pre');
    pre.id = 'twinlift-probe';
    pre.textContent = JSON.stringify(probe);
    document.body.appendChild(pre);
  }
  function readout(gd) { return gd.layout.annotations[0].text; }
  window.addEventListener('load', function () {
    var started = Date.now();
    (function wait() {
      var gd = document.getElementById('DIV_ID');
      var frames = gd && gd._transitionData && gd._transitionData._frames;
      if (!(frames && frames.length && gd._fullLayout && gd._fullLayout.scene)) {
        if (Date.now() - started < 20000) { return setTimeout(wait, 50); }
        probe.errors.push('timeout: the plot never rendered'); return report();
      }
      probe.frames = frames.length;
      probe.canvases = gd.querySelectorAll('canvas').length;
      probe.readout0 = readout(gd);
      Plotly.animate(gd, ['fK'], {mode: 'immediate', frame: {duration: 0, redraw: true},
                                  transition: {duration: 0}}).then(function () {
        probe.readoutK = readout(gd);
        var play = Array.prototype.filter.call(gd.querySelectorAll('.updatemenu-button'),
          function (b) { return b.textContent.indexOf('Play') >= 0; })[0];
        probe.play = !!play;
        play.dispatchEvent(new MouseEvent('click', {bubbles: true}));
        setTimeout(function () {
          probe.readoutPlaying = readout(gd);
          report();
        }, 1500);
      }, function (err) { probe.errors.push('animate failed: ' + err); report(); });
    })();
  });
})();
</script>"""

_CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
                   "--disable-quic", "--no-first-run", "--disable-background-networking",
                   "--disable-component-update", "--disable-sync", "--disable-extensions",
                   "--host-resolver-rules=MAP * ~NOTFOUND", "--window-size=1200,900",
                   "--virtual-time-budget=15000"]


def _chromium(url: str, tmp_path: Path, *extra: str) -> subprocess.CompletedProcess:
    profile = tmp_path / f"profile-{len(list(tmp_path.iterdir()))}"
    return subprocess.run([CHROMIUM, *_CHROMIUM_FLAGS, f"--user-data-dir={profile}", *extra, url],
                          capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)


def _probe(path: Path, tmp_path: Path, k: int, broken: bool = False) -> dict:
    """Open a test-only copy of the page with the probe (first in <head>); its report."""
    import html as html_text

    text = path.read_text()
    assert text.count("<head>") == 1
    probe = _PROBE.replace("DIV_ID", html.DIV_ID).replace("fK", f"f{k}")
    if broken:  # the negative control: errors the probe must see
        probe += ("<script>console.error('deliberate console error');</script>"
                  "<script>window.setTimeout(function () { undefinedFunction(); }, 10);</script>")
    probed = tmp_path / ("broken.html" if broken else "probed.html")
    probed.write_text(text.replace("<head>", "<head>" + probe, 1))
    done = _chromium(probed.as_uri(), tmp_path, "--dump-dom")
    found = re.search(r'<pre id="twinlift-probe">(.*?)</pre>', done.stdout, re.S)
    assert found, f"no probe report; chromium said:\n{done.stderr[-3000:]}"
    return json.loads(html_text.unescape(found.group(1)))


@needs_chromium
def test_the_probe_sees_javascript_errors(page, tmp_path):
    path, _ = page
    report = _probe(path, tmp_path, 1, broken=True)
    assert any("deliberate console error" in e for e in report["errors"]), report
    assert any("undefinedFunction" in e for e in report["errors"]), report


@needs_chromium
def test_html_opens_in_headless_chromium_without_errors(page, tmp_path):
    path, scene = page
    k = scene.n_frames // 2
    report = _probe(path, tmp_path, k)
    assert report["errors"] == [], report
    assert report["frames"] == scene.n_frames
    assert report["canvases"] >= 1  # the WebGL scene exists
    assert report["readout0"] == scene.readout[0]
    assert report["readoutK"] == scene.readout[k]  # the slider's frames carry the readout
    assert report["play"] and report["readoutPlaying"] != scene.readout[k]  # Play moves on
    assert report["readoutPlaying"] in scene.readout
    assert [r for r in report["resources"] if not r.startswith(("file:", "data:", "blob:"))] == []


@needs_chromium
def test_html_screenshot_is_not_blank(page, tmp_path):
    path, _ = page
    shot = tmp_path / "replay.png"
    done = _chromium(path.as_uri(), tmp_path, f"--screenshot={shot}")
    assert shot.exists(), done.stderr[-3000:]
    image = np.asarray(Image.open(shot).convert("RGB"), dtype=float)
    assert image.shape[:2] == (900, 1200)
    assert image.std() > 10  # not a uniform page
    # the 3-D scene (drawn by WebGL, in the middle of the page) shows its grey panes and
    # coloured traces: the desired path (red), the quadrotors (green, gold), the tension scale
    middle = image[250:650, 150:1000]
    pane = (np.abs(middle - 246).max(axis=2) < 4).mean()
    assert pane > 0.05, pane
    coloured = (middle.max(axis=2) - middle.min(axis=2) > 80).sum()
    assert coloured > 300, coloured


# --------------------------------------------------------------------------- CSV export


def _read(path):
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float) if len(rows) > 1 else np.empty((0,))


def test_export_csv_files_headers_and_values(run, tmp_path):
    result, archive = run
    paths = export_csv(archive, tmp_path / "csv")
    names = {p.name for p in paths}
    assert names == {"states.csv", "errors.csv", "forces.csv", "reference.csv", "quadrotors.csv",
                     "events.csv", "scenario.toml"}
    header, data = _read(tmp_path / "csv" / "states.csv")
    assert header[:4] == ["t (s)", "x_r_x (m)", "x_r_y (m)", "x_r_z (m)"]
    assert "omega_2_z (rad/s)" in header and "q_r_x (-)" in header
    np.testing.assert_array_equal(data[:, 0], result.t)  # exact: shortest round-trip text
    np.testing.assert_array_equal(data[:, 1:4], result.states["x_r"])
    np.testing.assert_array_equal(data[:, -3:], result.states["omega_2"])
    header, data = _read(tmp_path / "csv" / "errors.csv")
    assert header == ["t (s)", "e_x (m)", "e_v (m/s)", "e_qr (-)", "e_wr (rad/s)", "e_q1 (-)",
                      "e_w1 (rad/s)", "e_q2 (-)", "e_w2 (rad/s)"]
    np.testing.assert_array_equal(data[:, 1], result.errors["e_x"])
    header, data = _read(tmp_path / "csv" / "forces.csv")
    assert header[-4:] == ["|u1| (N)", "|u2| (N)", "T1 (N)", "T2 (N)"]
    np.testing.assert_array_equal(data[:, 1:4], result.inputs[:, 0])
    np.testing.assert_array_equal(data[:, -2:], result.tensions)
    header, data = _read(tmp_path / "csv" / "quadrotors.csv")
    np.testing.assert_array_equal(data[:, 4:7], result.quad_positions[:, 1])
    header, _ = _read(tmp_path / "csv" / "events.csv")
    assert header == ["kind", "time (s)", "step", "index", "value", "fatal", "message"]
    assert tl.scenario_from_toml((tmp_path / "csv" / "scenario.toml").read_text()) == \
        result.scenario


def test_exported_reference_flies_again_as_a_csv_reference(run, tmp_path):
    result, _ = run
    export_csv(result, tmp_path)
    position = CsvPosition(path=str(tmp_path / "reference.csv"))
    attitude = CsvAttitude(path=str(tmp_path / "reference.csv"))
    t = result.t[100:-100:50]
    exact = result.scenario.reference.position.evaluate(t, 2)
    np.testing.assert_allclose(position.evaluate(t, 0)[:, 0], exact[:, 0], atol=1e-9)
    np.testing.assert_allclose(position.evaluate(t, 2)[:, 2], exact[:, 2], atol=1e-4)
    np.testing.assert_allclose(attitude.evaluate(t, 0)[:, 0],
                               result.reference["q_r_d"][100:-100:50], atol=1e-12)


def test_export_writes_events_and_attitudes_when_present(run, tmp_path):
    result, _ = run
    event = tl.Event("tension_negative", 0.5, 250, 1, -0.1, False, "cable 2 would go slack")
    fake = SimpleNamespace(t=result.t, states=result.states, errors=result.errors,
                           inputs=result.inputs, tensions=result.tensions,
                           reference=result.reference, quad_positions=result.quad_positions,
                           events=(event,), attitudes=np.tile(np.eye(3), (result.t.size, 2, 1, 1)))
    paths = export_csv(fake, tmp_path)
    assert "attitudes.csv" in {p.name for p in paths} and "scenario.toml" not in {
        p.name for p in paths}
    header, data = _read(tmp_path / "attitudes.csv")
    assert header[1] == "R1_11 (-)" and header[-1] == "R2_33 (-)"
    np.testing.assert_array_equal(data[:, 1:], np.tile(np.eye(3).ravel(), (result.t.size, 2)))
    with (tmp_path / "events.csv").open(newline="") as f:
        rows = list(csv.reader(f))
    assert rows[1] == ["tension_negative", "0.5", "250", "1", "-0.1", "false",
                       "cable 2 would go slack"]


# --------------------------------------------------------------------------- the commands


def _parse(argv):
    parser = argparse.ArgumentParser(prog="twinlift")
    sub = parser.add_subparsers(dest="command", required=True)
    add_view_parser(sub)
    add_export_parser(sub)
    return parser.parse_args(argv)


def test_view_command_writes_gif_and_html_beside_the_archive(run, tmp_path, capsys):
    _, archive = run
    local = tmp_path / "run.h5"
    shutil.copy(archive, local)
    assert cmd_view(_parse(["view", str(local), "--fps", "3", "--speed", "2"])) == 0
    out = capsys.readouterr().out
    assert "run.gif" in out and "run.html" in out and "2x real time" in out
    expected = animate.frame_indices(np.arange(0, DURATION + 1e-9, 0.002), 2.0, 3.0)[0].size
    assert Image.open(tmp_path / "run.gif").n_frames == expected
    assert (tmp_path / "run.html").stat().st_size > 1_000_000  # plotly.js inline


def test_view_mp4_without_ffmpeg_says_so_and_still_writes_the_rest(run, tmp_path, capsys,
                                                                   monkeypatch):
    _, archive = run
    monkeypatch.setattr(animate, "ffmpeg_available", lambda: False)
    code = cmd_view(_parse(["view", str(archive), "--mp4", str(tmp_path / "a.mp4"), "--gif",
                            str(tmp_path / "a.gif"), "--fps", "2", "--max-frames", "3"]))
    captured = capsys.readouterr()
    assert code == 2
    assert "--mp4" in captured.err and "ffmpeg is not installed" in captured.err
    assert not (tmp_path / "a.mp4").exists()
    assert Image.open(tmp_path / "a.gif").n_frames == 3
    assert "frame rate lowered" in captured.out


def test_export_command_and_bad_archive(run, tmp_path, capsys):
    _, archive = run
    assert cmd_export(_parse(["export", str(archive), "--csv", str(tmp_path / "out")])) == 0
    assert "states.csv" in capsys.readouterr().out
    with pytest.raises(tl.ScenarioError, match="not a readable HDF5 file"):  # main: exit 2
        cmd_view(_parse(["view", str(tmp_path / "missing.h5")]))
    with pytest.raises(SystemExit):
        _parse(["view", str(archive), "--speed", "-1"])
