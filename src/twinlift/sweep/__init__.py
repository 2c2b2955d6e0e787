"""``twinlift sweep``: randomized scenarios in chunks, in-process or on a Dask cluster, resumable.

A sweep draws N samples of a scenario's ``[sweep]`` specification (:mod:`twinlift.sampling`),
cuts them into chunks of ``chunk_size`` consecutive sample indices, runs each chunk through the
batch kernel (:mod:`twinlift.batch`) and writes it to ``OUT/chunks/`` as soon as it is done.
Chunks are fixed by sample index, so the table does not depend on the number of workers or
threads, nor on the chunk size (each sample is computed alone by one thread: tested).

Engines: in-process on all cores (default); ``workers=K`` starts a ``LocalCluster`` of K worker
processes on the loopback interface; ``scheduler="tcp://HOST:PORT"`` uses an existing cluster.
Each chunk is a Dask task submitted with ``retries`` (a task that raises is retried) and a worker
that dies mid-chunk has its chunks rescheduled by the scheduler
(``distributed.scheduler.allowed-failures``, default 3). The client alone writes results, one
file per chunk index, so every sample is stored exactly once whatever was retried.

Output folder::

    sweep.h5              /samples and /metrics tables (one dataset per column), attrs: the
                          scenario TOML, seed, sizes, status ("completed" or "partial")
    sweep.json            summary: fraction converged, quantiles, fatal events, worst cases
    worst/*.toml          each worst case as a scenario of its own (``twinlift run`` it)
    *.png                 convergence vs initial cable-angle error, vs parameter error;
                          histogram of settling times
    manifest.json         what was asked (scenario, spec, N, seed, chunk size): checked on resume
    samples.h5            the samples, written first
    chunks/chunk-*.npz    finished chunks (the resume state)

Ctrl-C keeps every finished chunk and writes a partial ``sweep.h5``/``sweep.json``;
``resume=True`` (``--resume``) continues from the folder without redoing finished chunks.

This module runs the chunks and assembles the table; what the table says (summary, worst cases,
figures) is :mod:`twinlift.sweep.report`, and how the files are written is
:mod:`twinlift.io.tables`.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from twinlift.batch import (
    IMETRIC_SIZE,
    METRIC_SIZE,
    BatchProblem,
    arrays_from_samples,
    metrics_table,
    prepare_kernel,
    run_arrays,
)
from twinlift.errors import ScenarioError
from twinlift.io import tables
from twinlift.stability import check_step
from twinlift.sweep.report import (  # noqa: F401  (QUANTILES, summarize: re-exported)
    QUANTILES,
    json_default,
    scenario_without_sweep,
    summarize,
    sweep_figures,
    worst_order,
    write_worst,
)

MANIFEST_VERSION = 1


@dataclass
class SweepOutcome:
    """What :func:`run_sweep` did: the table (finished samples), status and where it wrote."""

    table: object  # pandas.DataFrame: samples joined with metrics, finished samples only
    status: str  # "completed" or "interrupted"
    out: Path
    summary: dict
    chunks_run: list[int] = field(default_factory=list)  # chunk indices computed by this call
    chunks_reused: list[int] = field(default_factory=list)  # found on disk (resume)


# ------------------------------------------------------------------------------------------------
# the unit of work (runs in the client process or on a Dask worker)
# ------------------------------------------------------------------------------------------------


def run_chunk(problem: BatchProblem, samples, parallel: bool | None = None,
              threads: int | None = None):
    """Metrics of one chunk of samples: ``(metrics (n, 33), imetrics (n, 6))``.

    On a Dask worker running several tasks at once (``nthreads > 1``) the serial kernel is used
    (parallelism comes from the worker's threads); with one task thread, the parallel kernel
    uses ``threads`` Numba threads (default: all of the process's).
    """
    from twinlift.batch import numba_threads

    if parallel is None:
        parallel = True
        try:
            from distributed import get_worker

            parallel = get_worker().state.nthreads <= 1
        except (ImportError, ValueError, AttributeError):
            pass
    arrays = arrays_from_samples(problem, samples)
    with numba_threads(threads):
        metrics, imetrics, _ = run_arrays(problem, arrays, parallel=parallel)
    return metrics, imetrics


def load_sweep(path: str | Path):
    """The table of a ``sweep.h5`` (or of its folder): samples joined with metrics, and its
    attributes (dict)."""
    return tables.read_sweep_file(path)


# ------------------------------------------------------------------------------------------------
# the sweep
# ------------------------------------------------------------------------------------------------


def _digest(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()


def _samples_digest(samples) -> str:
    h = hashlib.sha256()
    for column in samples.columns:
        h.update(str(column).encode())
        h.update(np.ascontiguousarray(samples[column].to_numpy()).tobytes())
    return h.hexdigest()


def run_sweep(scenario, *, samples: int | None = None, seed: int | None = None, spec=None,
              out: str | Path = "out/sweep", workers: int | None = None,
              scheduler: str | None = None, client=None, chunk_size: int | None = None,
              resume: bool = False, progress: bool = True, threads: int | None = None,
              retries: int = 3, worst: int = 5, figures: bool = True,
              connect_timeout: float = 20.0, replicates: bool = False) -> SweepOutcome:
    """Run (or resume) a sweep of ``scenario``; write the output folder; return the outcome.

    A scenario without a ``[sweep]`` table (and no ``spec``), or a spec that varies nothing,
    raises :class:`ScenarioError` unless ``replicates=True`` (N identical copies, on purpose).

    ``samples``, ``seed``, ``chunk_size`` default to the spec's (the scenario's ``[sweep]``
    table, or ``spec``); on resume the chunk size defaults to the one on disk. ``client``: an
    existing ``distributed.Client`` (else ``scheduler`` or ``workers``, else in-process);
    ``connect_timeout`` (s) bounds the wait for a ``scheduler``; ``retries`` is passed to every
    chunk's task.
    Ctrl-C returns with ``status = "interrupted"`` after saving what is done.
    """
    from twinlift.sampling import draw_samples, sweep_spec_of

    spec = sweep_spec_of(scenario, spec, replicates)
    n = spec.samples if samples is None else int(samples)
    seed = spec.seed if seed is None else int(seed)
    out = Path(out)
    manifest_path = out / "manifest.json"
    old = None
    if manifest_path.exists():
        old = json.loads(manifest_path.read_text())
    if chunk_size is None:
        chunk_size = int(old["chunk_size"]) if (resume and old) else spec.chunk_size
    if chunk_size <= 0:
        raise ScenarioError(f"chunk_size = {chunk_size}: must be a positive integer",
                            field="--chunk-size")
    if workers is not None and workers <= 0:
        raise ScenarioError(f"workers = {workers}: must be a positive integer", field="--workers")
    if workers is not None and scheduler is not None:
        raise ScenarioError("give --workers (a local cluster) or --scheduler (an existing one), "
                            "not both", field="--workers")
    problem = BatchProblem.from_scenario(
        scenario, settle_fraction=spec.settle_fraction, tolerance=spec.tolerance,
        window=spec.window, per_sample_disturbance=spec.disturbance.seeds == "per-sample")
    check_step(scenario)  # StepSizeWarning naming solver.dt, as simulate and simulate_batch warn
    table = draw_samples(spec, n, seed, scenario=scenario)
    if problem.random_channel.any() and "disturbance.seed" not in table:
        problem = BatchProblem.from_scenario(scenario, settle_fraction=spec.settle_fraction,
                                             tolerance=spec.tolerance, window=spec.window,
                                             per_sample_disturbance=False)
    base = scenario.to_dict()
    base.pop("sweep", None)
    manifest = {"version": MANIFEST_VERSION, "samples": n, "seed": seed,
                "chunk_size": int(chunk_size), "scenario": base,
                "spec": spec.model_dump(mode="json"), "samples_sha256": _samples_digest(table)}
    done_on_disk = tables.finished_chunks(out)
    if old is not None and (resume or done_on_disk):
        if not resume:
            raise ScenarioError(f"{out} already holds a sweep ({len(done_on_disk)} finished "
                                f"chunks): pass --resume to continue it, or choose another --out",
                                field="--out")
        differences = [k for k in ("version", "samples", "seed", "chunk_size", "scenario", "spec",
                                   "samples_sha256") if _digest(old.get(k)) != _digest(manifest[k])]
        if differences:
            raise ScenarioError(f"--resume: {out} holds a different sweep (differs in "
                                f"{', '.join(differences)}); use the same scenario and options, "
                                f"or another --out", field="--resume")
    elif done_on_disk and not resume:
        raise ScenarioError(f"{out}/chunks holds finished chunks but no manifest: choose "
                            f"another --out", field="--out")
    (out / "chunks").mkdir(parents=True, exist_ok=True)
    if old is None or not resume:
        manifest_path.write_text(json.dumps(manifest, indent=1) + "\n")
        tables.write_samples(out / "samples.h5", table)

    n_chunks = math.ceil(n / chunk_size)
    bounds = [(c * chunk_size, min(n, (c + 1) * chunk_size)) for c in range(n_chunks)]
    reused = sorted(c for c in done_on_disk if c < n_chunks) if resume else []
    todo = [c for c in range(n_chunks) if c not in set(reused)]
    # compile (or load) the kernel here, once, before any worker starts and before the clock:
    # the workers load it from the cache, and the rate counts no compile
    compile_s = prepare_kernel(problem, arrays_from_samples(problem, table.iloc[:1]),
                               progress=progress) if todo else 0.0
    started = time.perf_counter()
    computed: list[int] = []
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=n, initial=sum(bounds[c][1] - bounds[c][0] for c in reused),
                   unit="sample", desc=f"sweep {scenario.name}", smoothing=0.1)

    def finish(c, metrics, imetrics):
        start, stop = bounds[c]
        tables.save_chunk(out, c, start, stop, metrics, imetrics)
        computed.append(c)
        if bar is not None:
            bar.update(stop - start)

    status = "completed"
    try:
        if todo:
            if client is None and scheduler is None and workers is None:
                for c in todo:
                    start, stop = bounds[c]
                    finish(c, *run_chunk(problem, table.iloc[start:stop], parallel=True,
                                         threads=threads))
            else:
                _run_on_dask(problem, table, bounds, todo, finish, client=client,
                             scheduler=scheduler, workers=workers, retries=retries,
                             threads=threads, connect_timeout=connect_timeout)
    except KeyboardInterrupt:
        status = "interrupted"
        # a Ctrl-C between a chunk's rename and its bookkeeping must not lose the chunk: the
        # folder held none of ``todo`` at the start, so each one on disk now was written here
        computed[:] = sorted(set(computed) | (tables.finished_chunks(out) & set(todo)))
    finally:
        if bar is not None:
            bar.close()
    elapsed = time.perf_counter() - started
    return _assemble(scenario, problem, table, bounds, out, status, computed, reused, elapsed,
                     worst=worst, figures=figures, seed=seed, spec=spec, compile_s=compile_s)


def _run_on_dask(problem, table, bounds, todo, finish, *, client, scheduler, workers, retries,
                 threads, connect_timeout):
    import distributed

    own_cluster = own_client = None
    try:
        if client is None:
            if scheduler is not None:
                try:
                    client = own_client = distributed.Client(scheduler,
                                                             timeout=f"{connect_timeout}s")
                except (OSError, TimeoutError) as exc:
                    raise SweepFailed(f"cannot reach the Dask scheduler at {scheduler}: {exc}") \
                        from None
            else:
                import logging

                per_worker = max(1, (os.cpu_count() or 1) // workers)
                own_cluster = distributed.LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                    dashboard_address=None, silence_logs=logging.ERROR,
                    env={"NUMBA_NUM_THREADS": str(per_worker), "OMP_NUM_THREADS": "1"})
                client = own_client = distributed.Client(own_cluster)
                threads = threads or per_worker
        [problem_future] = client.scatter([problem], broadcast=True, hash=False)
        token = hashlib.sha256(os.urandom(16)).hexdigest()[:12]
        futures = {}
        for c in todo:
            start, stop = bounds[c]
            future = client.submit(run_chunk, problem_future, table.iloc[start:stop], None,
                                   threads, key=f"twinlift-chunk-{token}-{c:06d}",
                                   retries=retries, pure=False)
            futures[future] = c
        seen = set()
        try:
            for future in distributed.as_completed(futures):
                c = futures[future]
                if c in seen:  # cannot happen with unique keys; kept as the exactly-once guard
                    continue
                try:
                    metrics, imetrics = future.result()
                except Exception as exc:  # KilledWorker after allowed-failures, or a bug
                    raise SweepFailed(f"chunk {c} failed on the cluster: "
                                      f"{type(exc).__name__}: {exc}") from exc
                seen.add(c)
                finish(c, metrics, imetrics)
        finally:
            client.cancel(list(futures))
    finally:
        if own_client is not None:
            own_client.close()
        if own_cluster is not None:
            own_cluster.close()


class SweepFailed(RuntimeError):
    """The engine could not complete the sweep (scheduler unreachable, chunk failed for good)."""


# ------------------------------------------------------------------------------------------------
# assembling the table, the summary, worst cases, figures
# ------------------------------------------------------------------------------------------------


def _assemble(scenario, problem, table, bounds, out, status, computed, reused, elapsed, *,
              worst, figures, seed, spec, compile_s=0.0) -> SweepOutcome:
    done = sorted(set(computed) | set(reused))
    pieces_m, pieces_i, rows = [], [], []
    for c in done:
        start, stop = bounds[c]
        m, im = tables.load_chunk(out, c, start, stop)
        pieces_m.append(m)
        pieces_i.append(im)
        rows.extend(range(start, stop))
    metrics = np.concatenate(pieces_m) if pieces_m else np.empty((0, METRIC_SIZE))
    imetrics = np.concatenate(pieces_i) if pieces_i else np.empty((0, IMETRIC_SIZE), np.int64)
    samples = table.iloc[rows]
    result = metrics_table(problem, metrics, imetrics, index=samples.index)
    full = samples.join(result) if len(samples.columns) else result
    complete = len(rows) == len(table)
    if status == "completed" and not complete:
        status = "interrupted"
    summary = summarize(full, problem, scenario)
    summary.update({"status": status, "samples": len(table), "samples_done": len(rows),
                    "chunks_total": len(bounds), "chunks_done": len(done),
                    "chunks_run_now": len(computed), "chunks_reused": len(reused),
                    "seed": seed, "method": spec.method, "chunk_size": bounds[0][1] - bounds[0][0]
                    if bounds else 0, "elapsed_s": elapsed, "compile_s": compile_s,
                    "scenario_steps_per_s": (sum(bounds[c][1] - bounds[c][0] for c in computed)
                                             * problem.n_steps / elapsed) if elapsed > 0 else None,
                    "convergence_criterion": (
                        f"completed without a fatal event, and every error norm <= "
                        f"{problem.tolerance} during the final {problem.window} s")})
    summary["worst"] = write_worst(scenario, full, out, worst)
    from twinlift._version import __version__

    tables.write_sweep_file(out / "sweep.h5", samples, result, {
        "status": "completed" if status == "completed" else "partial",
        "scenario_toml": scenario_without_sweep(scenario).to_toml(),
        "spec": json.dumps(spec.model_dump(mode="json")), "seed": seed, "samples": len(table),
        "samples_done": len(rows), "twinlift_version": __version__})
    if figures and len(full):
        summary["figures"] = [p.name for p in sweep_figures(full, problem, scenario, out)]
    (out / "sweep.json").write_text(json.dumps(summary, indent=2, default=json_default) + "\n")
    return SweepOutcome(table=full, status=status, out=out, summary=summary,
                        chunks_run=sorted(computed), chunks_reused=list(reused))
