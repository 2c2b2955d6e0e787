"""Ctrl-C during ``twinlift run``: a real SIGINT sent to a real process (and SIGTERM).

The kernel runs in chunks of ``twinlift.engine.driver.CHUNK`` samples; a SIGINT is seen between two
chunks (a compiled chunk cannot be interrupted), ``simulate`` returns status "interrupted" with
the samples computed so far, and the CLI saves them as a partial archive and exits 130.

No test here depends on timing: the child prints a line when its fourth chunk starts (the
test signals it then, while the kernel runs), and it waits for the signal before a fifth, so
the run cannot end first however loaded the machine is. Every wait is bounded (minutes).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import warnings

import h5py
import numpy as np
import pytest

import twinlift as tl
from twinlift.cli import main
from twinlift.engine import driver

#: 5e5 RK4 steps: far more chunks than the child ever runs
STEPS = 500_000
DT = 2e-5
#: bound of every wait on the child (s): generous, only reached when something is broken
WAIT = 600
MARKER = "twinlift-test: chunk 3 started"

#: ``twinlift ...`` in a child that (a) handles SIGINT like a terminal's Ctrl-C even when started
#: with SIGINT ignored (a background job of a non-interactive shell), (b) prints MARKER on stdout
#: when chunk 3 starts and (c) blocks before chunk 4 until a signal arrives
CHILD = f"""
import importlib, signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)
driver = importlib.import_module("twinlift.engine.driver")
real = driver.run_in_chunks

def run_in_chunks(run_chunk, n, progress, label):
    calls = []

    def chunk(k0, k1):
        calls.append(k0)
        if len(calls) == 4:
            print({MARKER!r}, flush=True)
        elif len(calls) == 5:
            while True:
                signal.pause()  # the signal handler raises KeyboardInterrupt
        return run_chunk(k0, k1)

    return real(chunk, n, progress, label)

driver.run_in_chunks = run_in_chunks
from twinlift.cli import main
sys.exit(main(sys.argv[1:]))
"""


def _wait_for_line(proc, line: str, stderr_path) -> None:
    """Read ``proc``'s stdout until ``line`` (a child that exits ends the read)."""
    seen = []
    for got in proc.stdout:
        seen.append(got)
        if got.rstrip("\n") == line:
            return
    proc.wait(timeout=WAIT)
    pytest.fail(f"the child exited ({proc.returncode}) before printing {line!r}; stdout: "
                f"{''.join(seen)!r}; stderr: {stderr_path.read_text()}")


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
    stderr_path = tmp_path / "stderr.txt"  # a file, not a pipe: it can never fill and block
    with open(stderr_path, "w") as stderr:
        proc = subprocess.Popen(
            [sys.executable, "-c", CHILD, "run", str(scenario_file), "--out", str(out),
             "--no-figures"],
            stdout=subprocess.PIPE, stderr=stderr, text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        # reading stdout blocks until the line or EOF; the watchdog bounds a hung child
        watchdog = threading.Timer(WAIT, proc.kill)
        watchdog.start()
        try:
            _wait_for_line(proc, MARKER, stderr_path)
        finally:
            watchdog.cancel()
        proc.send_signal(signum)  # chunk 3 runs, or the child waits before chunk 4
        proc.communicate(timeout=WAIT)
        code = proc.returncode
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    err = stderr_path.read_text()

    assert code == 128 + signum, err  # the shell's convention: 130 for SIGINT
    last = err.replace("\r", "\n").strip().splitlines()[-1]
    assert last.startswith("twinlift: interrupted at t = ") and str(out) in last, last

    res = tl.load_result(out / "run.h5")
    n = res.t.size
    assert res.status == "interrupted" and not res.ok
    # chunks 0-2 are done; chunk 3 is kept when the signal came after it
    assert n in (3 * driver.CHUNK, 4 * driver.CHUNK), n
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


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_running_the_cli_in_process_leaves_the_sigterm_handler_alone(tmp_path):
    # the CLI handles SIGTERM like Ctrl-C only while it runs: a handler left behind would turn
    # a SIGTERM to the calling process (a test runner's, a job scheduler's) into a
    # KeyboardInterrupt in whatever it does next, e.g. an "interrupted" simulation
    before = signal.getsignal(signal.SIGTERM)
    out = tmp_path / "o"
    assert main(["run", "--preset", "paper", "--duration", "0.1", "--out", str(out),
                 "--no-figures", "--quiet"]) == 0
    assert signal.getsignal(signal.SIGTERM) is before
