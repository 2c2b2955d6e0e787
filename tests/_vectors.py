"""Where the conformance vectors are read from: the one lookup every test and benchmark uses.

The file lives in the repository, ``tests/data/controller_vectors.json`` (see
``tests/data/README.md``). The environment variable ``TWINLIFT_VECTORS`` is the only, optional,
override: set it to the path of another ``controller_vectors.json`` to check against that file.

This module imports nothing but the standard library, so that ``benchmarks/numpy_baseline.py``
(which must not depend on ``twinlift``) can load it too.
"""

from __future__ import annotations

import os
from pathlib import Path

ENV_VAR = "TWINLIFT_VECTORS"
DATA_DIR = Path(__file__).resolve().parent / "data"
DEFAULT_PATH = DATA_DIR / "controller_vectors.json"
# SHA-256 of the file as received; tests/test_vectors.py checks it so that an edit is caught
SHA256 = "52c1cded00905cd3b37398cd80d65a226addeaf8c659285314ade780250e6929"


def vectors_path() -> Path:
    """The conformance-vector file: ``$TWINLIFT_VECTORS`` if set and non-empty, else the copy in
    ``tests/data/``.

    Raises FileNotFoundError (one line naming the path and where it came from) if it is missing.
    """
    override = os.environ.get(ENV_VAR)
    path = Path(override) if override else DEFAULT_PATH
    if not path.is_file():
        origin = f"{ENV_VAR}={override!r}" if override else "the repository copy"
        raise FileNotFoundError(f"conformance vectors not found: {path} ({origin}); unset "
                                f"{ENV_VAR} to use {DEFAULT_PATH}")
    return path
