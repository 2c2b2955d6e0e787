"""The files twinlift writes and reads back (h5py, NumPy; pandas for tables).

* :mod:`twinlift.io.hdf5` — the run archive ``run.h5`` of a :class:`~twinlift.Result`
  (``docs/archive.md``): :func:`save_result`, :func:`read_archive`;
* :mod:`twinlift.io.tables` — the sweep folder's files (``docs/sweeps.md``): tables in HDF5,
  ``sweep.h5``, ``samples.h5`` and the chunk files that make a sweep resumable.

CSV export of a run is :mod:`twinlift.export` (it loads results, so it sits above them).
"""

from __future__ import annotations

from twinlift.io.hdf5 import (
    ERROR_UNITS,
    FORMAT,
    FORMAT_VERSION,
    OPTIONAL_SERIES,
    STATE_UNITS,
    read_archive,
    save_result,
)

__all__ = ["ERROR_UNITS", "FORMAT", "FORMAT_VERSION", "OPTIONAL_SERIES", "STATE_UNITS",
           "read_archive", "save_result"]
