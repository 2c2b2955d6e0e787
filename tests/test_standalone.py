"""A clone stands on its own: the conformance-vector tests pass in a copy with no reference folder.

The repository's files (``git ls-files --cached --others --exclude-standard``: tracked files plus
new, not ignored ones) are copied into a fresh temporary folder that has no ``shared/`` beside
it or above it, and the vector tests run there in a subprocess that imports the copy's package.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
VECTOR_TESTS = ("tests/test_vectors.py", "tests/test_vectors_elastic_attitude.py")
# where the project's code, tests and build files live (the places that must not point outside)
CODE_PLACES = ("src", "tests", "benchmarks", ".ci", "Makefile", "pyproject.toml")
# written split so that this file does not match itself
FORBIDDEN = ("../" + "shared", "/work/" + "shared", 'parent / "' + 'shared"')
SUBPROCESS_TIMEOUT = 600  # s; a hang fails instead of blocking the suite (a normal run is ~1 min)

pytestmark = pytest.mark.skipif(shutil.which("git") is None, reason="git is not available")


def _repository_files() -> list[str]:
    """Paths (relative to the repository) of tracked and untracked-but-not-ignored files."""
    out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                         cwd=REPO, capture_output=True, check=True).stdout
    return sorted({name for name in out.decode().split("\0") if name})


@pytest.fixture(scope="module")
def clone(tmp_path_factory) -> Path:
    """A copy of the repository's files in a fresh folder with no ``shared/`` anywhere above."""
    copy = tmp_path_factory.mktemp("standalone") / "twinlift"
    for name in _repository_files():
        source = REPO / name
        if not source.is_file():  # deleted in the work tree but still in the index
            continue
        target = copy / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(source, target)
    for folder in (copy, *copy.parents):
        assert not (folder / "shared").exists(), f"{folder / 'shared'} exists beside the copy"
    return copy


def _environment(copy: Path, cache: Path) -> dict[str, str]:
    """The test environment: the copy's package first on the path, no vectors override."""
    env = {key: value for key, value in os.environ.items() if key != "TWINLIFT_VECTORS"}
    env["PYTHONPATH"] = str(copy / "src")
    env["NUMBA_CACHE_DIR"] = str(cache)
    return env


def test_copy_has_the_data_file(clone):
    assert (clone / "tests" / "data" / "controller_vectors.json").is_file()
    assert (clone / "tests" / "data" / "README.md").is_file()


def test_copy_has_no_reference_to_the_shared_folder(clone):
    hits = []
    for place in CODE_PLACES:
        root = clone / place
        files = [root] if root.is_file() else sorted(p for p in root.rglob("*") if p.is_file())
        for path in files:
            text = path.read_bytes().decode("utf-8", errors="replace")
            hits += [f"{path.relative_to(clone)}: {bad!r}" for bad in FORBIDDEN if bad in text]
    assert not hits, "references to the shared folder: " + "; ".join(hits)


def test_vector_tests_pass_in_the_copy(clone, tmp_path):
    env = _environment(clone, tmp_path / "numba-cache")
    probe = subprocess.run(
        [sys.executable, "-c", "import twinlift; print(twinlift.__file__)"],
        cwd=clone, env=env, capture_output=True, text=True, timeout=SUBPROCESS_TIMEOUT)
    assert probe.returncode == 0, probe.stderr
    assert Path(probe.stdout.strip()).resolve().is_relative_to(clone.resolve()), (
        f"the subprocess imported {probe.stdout.strip()}, not the copy's package")

    run = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *VECTOR_TESTS],
        cwd=clone, env=env, capture_output=True, text=True, timeout=SUBPROCESS_TIMEOUT)
    output = run.stdout + run.stderr
    assert run.returncode == 0, output[-4000:]
    summary = output.strip().splitlines()[-1]
    assert " passed" in summary, summary
    assert "error" not in summary and "skipped" not in summary, summary
