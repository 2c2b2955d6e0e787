"""Fast start-up: parsing the command line imports none of the heavy libraries.

That property is what makes ``twinlift --version`` / ``--help`` take a tenth of a second
(``benchmarks/bench_startup.py`` measures the time; no timing is asserted here). Every check
runs in a fresh interpreter, since this test session has long imported everything.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

import twinlift as tl

HEAVY = ("numpy", "numba", "scipy", "matplotlib", "pydantic", "h5py", "dask", "plotly",
         "pandas")

_PROBE = """
import json, sys
{code}
print(json.dumps(sorted(m for m in {heavy!r} if m in sys.modules)))
"""


def _heavy_modules_after(code: str) -> list[str]:
    """The heavy top-level modules loaded by ``code`` in a fresh interpreter."""
    probe = _PROBE.format(code=code, heavy=HEAVY)
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          check=True, timeout=120)
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_importing_the_package_and_the_cli_loads_nothing_heavy():
    assert _heavy_modules_after("import twinlift, twinlift.cli") == []


@pytest.mark.parametrize("argv", [["--version"], ["--help"], ["run", "--help"],
                                  ["reproduce", "--help"], ["scenario", "--help"]])
def test_version_and_help_load_nothing_heavy(argv):
    code = ("import contextlib, io\n"
            "from twinlift.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    try:\n"
            f"        main({argv!r})\n"
            "    except SystemExit as exc:\n"
            "        assert exc.code == 0, exc.code\n")
    assert _heavy_modules_after(code) == []


def test_help_still_lists_every_subcommand():
    done = subprocess.run([sys.executable, "-m", "twinlift", "--help"], capture_output=True,
                          text=True, check=True, timeout=120)
    for command in ("reproduce", "run", "scenario", "certify", "disturb", "perturbation",
                    "sweep", "view", "export"):
        assert command in done.stdout, command


def test_a_study_subcommand_still_gets_its_own_options():
    done = subprocess.run([sys.executable, "-m", "twinlift", "view", "--help"],
                          capture_output=True, text=True, check=True, timeout=120)
    assert "--max-frames" in done.stdout and "--gif" in done.stdout


def test_every_public_name_is_listed_and_resolves():
    names = set(tl.__all__)
    assert {"simulate", "Scenario", "plots", "simulate_batch", "certify", "load_result",
            "run_sweep", "load_sweep", "disturbance_study", "__version__"} <= names
    assert names <= set(dir(tl))
    for name in sorted(names):
        assert getattr(tl, name) is not None, name
    assert tl.plots.__name__ == "twinlift.viz.plots"
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        tl.nonexistent  # noqa: B018


def test_simulate_stays_the_function_when_its_submodule_is_imported():
    code = ("import twinlift as tl\n"
            "import twinlift.simulate\n"
            "from twinlift.simulate import simulate\n"
            "assert tl.simulate is simulate, tl.simulate\n"
            "assert callable(tl.simulate)\n")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
