"""Compiling says so: one line before, the time after, nothing when the kernel is cached."""

from __future__ import annotations

from numba import njit

from twinlift.engine import notice


def _fresh_kernel():
    """A kernel no process has compiled (no on-disk cache: it always compiles)."""
    @njit
    def twice(x):
        return 2.0 * x

    return twice


def test_a_cold_kernel_is_announced_before_it_compiles_and_then_not_again(capsys):
    kernel = _fresh_kernel()
    assert not notice.is_cached(kernel, notice.signature_of((1.0,)))
    seconds = notice.prepare([(kernel, (1.0,))], None, "the test kernel", 3)
    err = capsys.readouterr().err.splitlines()
    assert err[0] == ("twinlift: compiling the test kernel once (about 3 s on 2 cores); "
                      "cached afterwards")
    assert err[-1].startswith("twinlift: compiled in ") and seconds > 0.0
    assert kernel.overloads and notice.is_compiled(kernel, notice.signature_of((1.0,)))
    assert notice.prepare([(kernel, (1.0,))], None, "the test kernel", 3) == 0.0
    assert capsys.readouterr().err == ""


def test_progress_false_compiles_silently(capsys):
    kernel = _fresh_kernel()
    assert notice.prepare([(kernel, (1.0,))], False, "the test kernel", 3) > 0.0
    assert capsys.readouterr().err == "" and kernel.overloads


def test_an_early_announcement_ends_with_the_compile_it_announced(capsys):
    kernel = _fresh_kernel()
    assert notice.begin_early(kernel, "the test kernel", 3)
    assert not notice.begin("another", 1)  # one announcement at a time
    notice.prepare([(kernel, (1.0,))], None, "the test kernel", 3)
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 2 and lines[0].startswith("twinlift: compiling the test kernel")
    assert lines[1].startswith("twinlift: compiled in ")
    notice.end()  # nothing in progress: nothing printed
    assert capsys.readouterr().err == ""
    assert not notice.begin_early(kernel, "the test kernel", 3)  # compiled now


def test_simulate_announces_a_cold_loop_first(monkeypatch, capsys):
    """The announcement comes before anything of the run compiles (the loop's line is the first
    line of the run); here the loop is cached, so a cold one is simulated."""
    import warnings

    import twinlift as tl

    monkeypatch.setattr(notice, "has_any_cached", lambda kernel: False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tl.simulate(tl.Scenario.preset("paper").replace({"solver.duration": 0.1}))
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].startswith("twinlift: compiling the simulation kernels of the reduced plant")
    assert lines[-1].startswith("twinlift: compiled in ")
