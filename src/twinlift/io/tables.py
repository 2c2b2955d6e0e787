"""Sweep files: tables in HDF5 (one dataset per column), the samples file and the chunk files.

A sweep folder (:mod:`twinlift.sweep`, ``docs/sweeps.md``) holds::

    sweep.h5              /samples and /metrics tables, attrs: the scenario TOML, seed, sizes,
                          status ("completed" or "partial"), twinlift_version
    samples.h5            /samples, written before the first chunk runs
    chunks/chunk-*.npz    finished chunks: start, stop, metrics (n, METRIC_SIZE) float64,
                          imetrics (n, IMETRIC_SIZE) int64 (the resume state)

A table group stores ``attrs["columns"]`` (JSON list of the column names), ``index`` (int64)
and one dataset ``cNNNN`` per column (categoricals as int codes with a ``categories``
attribute). Every file is written under a temporary name and renamed, so a file is either
complete or absent. h5py only; pandas is imported when a table is read or written.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import h5py
import numpy as np

from twinlift.errors import ScenarioError


def write_table(group, table) -> None:
    """``table`` (a pandas DataFrame) into the HDF5 ``group``: one dataset per column."""
    import pandas as pd

    group.attrs["columns"] = json.dumps([str(c) for c in table.columns])
    group.create_dataset("index", data=np.asarray(table.index, dtype=np.int64))
    for i, column in enumerate(table.columns):
        values = table[column]
        name = f"c{i:04d}"
        if isinstance(values.dtype, pd.CategoricalDtype):
            ds = group.create_dataset(name, data=values.cat.codes.to_numpy(np.int64))
            ds.attrs["categories"] = json.dumps([str(c) for c in values.cat.categories])
        else:
            ds = group.create_dataset(name, data=values.to_numpy())
        ds.attrs["name"] = str(column)


def read_table(group):
    """The DataFrame :func:`write_table` wrote into ``group`` (index named ``sample``)."""
    import pandas as pd

    columns = json.loads(group.attrs["columns"])
    data = {}
    for i, column in enumerate(columns):
        ds = group[f"c{i:04d}"]
        values = ds[()]
        if "categories" in ds.attrs:
            categories = json.loads(ds.attrs["categories"])
            values = pd.Categorical.from_codes(values, categories=categories)
        data[column] = values
    return pd.DataFrame(data, index=pd.Index(group["index"][()], name="sample"))


def write_tables(path: Path, tables: dict, attrs: dict | None = None) -> None:
    """An HDF5 file of ``tables`` (group name -> DataFrame) and root attributes ``attrs``,
    written under a temporary name and renamed (complete or absent)."""
    tmp = path.with_name(path.name + ".tmp")
    with h5py.File(tmp, "w") as f:
        for name, table in tables.items():
            write_table(f.create_group(name), table)
        for key, value in (attrs or {}).items():
            f.attrs[key] = value
    os.replace(tmp, path)


def write_sweep_file(path: Path, samples, metrics, attrs: dict) -> None:
    """``sweep.h5``: the ``samples`` and ``metrics`` tables and the root attributes ``attrs``."""
    write_tables(path, {"samples": samples, "metrics": metrics}, attrs)


def read_sweep_file(path: str | Path):
    """The table of a ``sweep.h5`` (or of the folder holding one): samples joined with
    metrics, and its attributes (dict)."""
    path = Path(path)
    if path.is_dir():
        path = path / "sweep.h5"
    with h5py.File(path, "r") as f:
        samples = read_table(f["samples"])
        metrics = read_table(f["metrics"])
        attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
    table = samples.join(metrics) if len(samples.columns) else metrics
    return table, attrs


def write_samples(path: Path, samples) -> None:
    """The samples file (``samples.h5``): one table, ``/samples``."""
    write_tables(path, {"samples": samples})


def read_samples(path: Path):
    """The table :func:`write_samples` wrote."""
    with h5py.File(path, "r") as f:
        return read_table(f["samples"])


def chunk_path(out: Path, c: int) -> Path:
    """Where the finished chunk ``c`` of the sweep folder ``out`` lives."""
    return out / "chunks" / f"chunk-{c:06d}.npz"


def chunk_tmp_path(out: Path, c: int) -> Path:
    """Where chunk ``c`` is written before its rename: never matches ``chunk-*.npz``."""
    return out / "chunks" / f".chunk-{c:06d}.npz.tmp"


def save_chunk(out: Path, c: int, start: int, stop: int, metrics, imetrics) -> None:
    """Write chunk ``c`` (samples ``start .. stop−1``) atomically: its final name appears only
    once the file is complete."""
    path, tmp = chunk_path(out, c), chunk_tmp_path(out, c)
    with open(tmp, "wb") as f:  # a file object: np.savez would append ".npz" to a name
        np.savez(f, start=start, stop=stop, metrics=metrics, imetrics=imetrics)
    os.replace(tmp, path)  # atomic: a chunk file is either complete or absent


def load_chunk(out: Path, c: int, start: int, stop: int):
    """``(metrics, imetrics)`` of chunk ``c``; a chunk that holds other samples than
    ``start .. stop−1`` is refused (a folder of another sweep)."""
    with np.load(chunk_path(out, c)) as data:
        if int(data["start"]) != start or int(data["stop"]) != stop:
            raise ScenarioError(f"{chunk_path(out, c)}: holds samples {int(data['start'])}.."
                                f"{int(data['stop'])}, expected {start}..{stop}",
                                field="--resume")
        return data["metrics"], data["imetrics"]


def finished_chunks(out: Path) -> set[int]:
    """Indices of the finished chunks in the sweep folder ``out`` (none if it has none)."""
    folder = out / "chunks"
    if not folder.is_dir():
        return set()
    done = set()
    for p in folder.glob("chunk-*.npz"):
        stem = p.name[len("chunk-"):-len(".npz")]
        if stem.isdigit():
            done.add(int(stem))
    return done
