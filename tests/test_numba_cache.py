"""The cross-process lock around twinlift's Numba cache files (twinlift/_numba_cache.py)."""

from __future__ import annotations

import subprocess
import sys

import pytest

fcntl = pytest.importorskip("fcntl")

from twinlift import _numba_cache  # noqa: E402


class _FakeCacheFile:
    """Stands in for numba.core.caching.IndexDataCacheFile: a folder and a save."""

    def __init__(self, folder):
        self._cache_path = str(folder)
        self.lock_was_held = None

    def save(self, key, data):
        # another open file description of the lock file cannot take it while save runs
        with open(f"{self._cache_path}/{_numba_cache.LOCK_NAME}", "a") as other:
            try:
                fcntl.flock(other, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                self.lock_was_held = True
            else:
                fcntl.flock(other, fcntl.LOCK_UN)
                self.lock_was_held = False
        return key, data


def test_a_save_in_a_twinlift_cache_folder_holds_the_lock(tmp_path):
    folder = tmp_path / "twinlift" / "engine" / "__pycache__"
    folder.mkdir(parents=True)
    cache = _FakeCacheFile(folder)
    locked_save = _numba_cache._locked(_FakeCacheFile.save)
    assert locked_save(cache, "key", b"data") == ("key", b"data")
    assert cache.lock_was_held is True
    # released afterwards: a non-blocking lock succeeds
    with open(folder / _numba_cache.LOCK_NAME, "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        fcntl.flock(f, fcntl.LOCK_UN)


def test_other_cache_folders_are_left_alone(tmp_path):
    folder = tmp_path / "someone_else" / "__pycache__"
    folder.mkdir(parents=True)
    cache = _FakeCacheFile(folder)
    _numba_cache._locked(_FakeCacheFile.save)(cache, "key", b"data")
    assert cache.lock_was_held is False


def test_numba_installs_the_lock_through_the_entry_point_in_a_fresh_process():
    # nothing of twinlift imports _numba_cache: Numba runs the numba_extensions entry point
    # before its first compilation
    code = ("from twinlift.geometry import add\nimport numpy as np\nadd(np.ones(3), np.ones(3))\n"
            "from twinlift._numba_cache import installed\nprint(installed())\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=600, check=True)
    assert out.stdout.strip() == "True", out.stderr


def test_install_is_idempotent():
    assert _numba_cache.install() is True
    from numba.core.caching import IndexDataCacheFile

    save = IndexDataCacheFile.save
    assert _numba_cache.install() is True
    assert IndexDataCacheFile.save is save
    assert _numba_cache.installed()
