"""Ctrl-C during ``twinlift run``: a real SIGINT sent to a real process (and SIGTERM).

The kernel runs in chunks of ``twinlift.simulate.CHUNK`` samples; a SIGINT is seen between two
chunks (a compiled chunk cannot be interrupted), ``simulate`` returns status "interrupted" with
the samples computed so far, and the CLI saves them as a partial archive and exits 130.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
import warnings

import h5py
import numpy as np
import pytest

import twinlift as tl

#: 5e5 RK4 steps (several seconds): long enough to be interrupted while the kernel runs
STEPS = 500_000
DT = 2e-5


def _default_sigint():  # pragma: no cover - runs in the child
    # a process started from a non-interactive shell in the background inherits SIGINT ignored,
    # and Python then installs no KeyboardInterrupt handler; the test wants a user's terminal
    signal.signal(signal.SIGINT, signal.SIG_DFL)


class _Reader(threading.Thread):
    """Collects a pipe's bytes; ``started`` is set on the first one."""

    def __init__(self, pipe):
        super().__init__(daemon=True)
        self.pipe = pipe
        self.chunks: list[bytes] = []
        self.started = threading.Event()

    def run(self):
        for chunk in iter(lambda: self.pipe.read1(4096), b""):
            self.chunks.append(chunk)
            self.started.set()

    @property
    def text(self) -> str:
        return b"".join(self.chunks).decode(errors="replace")


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
@pytest.mark.parametrize("signum", [
    signal.SIGINT,
    signal.SIGTERM,
], ids=["SIGINT", "SIGTERM"])
def test_a_signal_leaves_a_loadable_partial_archive(signum, tmp_path):
    sc = tl.Scenario.preset("paper").replace(
        {"solver.integrator": "rk4", "solver.dt": DT, "solver.duration": STEPS * DT}, name="long")
    assert sc.solver.n_steps == STEPS
    scenario_file = sc.save(tmp_path / "long.toml")
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "twinlift", "run", str(scenario_file), "--out", str(out),
         "--no-figures"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, preexec_fn=_default_sigint,
        env={**os.environ, "PYTHONUNBUFFERED": "1"})
    stdout, stderr = _Reader(proc.stdout), _Reader(proc.stderr)
    stdout.start()
    stderr.start()
    try:
        # the progress bar (stderr) appears after the first chunk: the kernel is running
        assert stderr.started.wait(timeout=120), "no progress output from `twinlift run`"
        assert proc.poll() is None, "the run ended before it could be interrupted"
        time.sleep(0.2)  # a few more chunks
        proc.send_signal(signum)
        code = proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    stdout.join(timeout=10)
    stderr.join(timeout=10)

    assert code == 128 + signum, stderr.text  # the shell's convention: 130 for SIGINT
    last = stderr.text.replace("\r", "\n").strip().splitlines()[-1]
    assert last.startswith("twinlift: interrupted at t = ") and str(out) in last, last

    res = tl.load_result(out / "run.h5")
    n = res.t.size
    assert res.status == "interrupted" and not res.ok
    assert 0 < n < STEPS + 1
    np.testing.assert_array_equal(res.t, np.arange(n) * DT)
    for name in ("state", "inputs", "tensions", "error_array", "reference_array"):
        values = getattr(res, name)
        assert values.shape[0] == n and np.isfinite(values).all(), name
    with h5py.File(out / "run.h5", "r") as f:
        assert bool(f.attrs["partial"]) is True and f.attrs["status"] == "interrupted"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["n_samples"] == n

    # the samples kept are those of an uninterrupted run: nothing half-written
    m = min(n, 5000)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        head = tl.simulate(sc, duration=(m - 1) * DT, progress=False)
    assert head.t.size == m
    np.testing.assert_array_equal(res.state[:m], head.state)
    np.testing.assert_array_equal(res.inputs[:m], head.inputs)
