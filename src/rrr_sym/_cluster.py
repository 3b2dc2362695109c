"""Running the chunks of a study: on this machine's cores, or on a Dask distributed cluster.

`run_chunks` calls ``job(i)`` for every chunk index ``i`` and hands each
result to ``on_result(i, result)`` in the calling thread, in completion
order.  Where the chunks run is the only thing the ``scheduler`` changes:

* ``None``: a pool of ``workers`` threads in this process (the compiled loop
  releases the GIL while it runs);
* ``"local:N"``: a Dask ``LocalCluster`` of N worker processes with one
  thread each and no dashboard, started for the call and closed after it
  (also on an error or Ctrl-C);
* any other string: the address of a running Dask scheduler
  (``"tcp://HOST:8786"``), reached within ``timeout`` seconds.

Dask is an optional dependency (``pip install "rrr_sym[cluster]"``): it is
imported only when a scheduler is given, so this module and the local path
work without it.  Scheduler problems raise `ClusterUnavailable` (a
ValueError), a chunk that raises is reported as `ChunkFailed` naming it;
`check_scheduler` checks a scheduler string before any work starts.
"""
from __future__ import annotations

import concurrent.futures
import contextlib
import dataclasses
import logging
import math
import multiprocessing
import numbers
import os
import pickle
import re
import sys
import time
import uuid

import numpy as np

from ._core import validate
from ._core.signals import ignore_interrupts
from .errors import InputError, RunFailed

__all__ = ["run_chunks", "check_scheduler", "ChunkStats", "ClusterUnavailable", "ChunkFailed", "INSTALL_HINT"]

#: What a user runs to get the Dask executors.
INSTALL_HINT = 'pip install "rrr_sym[cluster]"'
#: The largest N of ``local:N``: more processes than that on one machine is a typing slip.
MAX_LOCAL_WORKERS = 256
#: The most threads of the local pool.
MAX_THREADS = 1024
#: Chunks submitted per worker thread at a time: enough to keep every worker busy while results travel back,
#: few enough that a million-run study never holds more than a handful of results in memory.
WINDOW_PER_WORKER = 2
#: A job that pickles to more bytes than this is sent to every Dask worker once (scattered) instead of with
#: every chunk.
EMBED_JOB_BYTES = 1 << 20
#: How often (s) the Dask path asks the scheduler how many worker threads it has (a cluster can grow or shrink).
WINDOW_REFRESH_SECONDS = 5.0

_EXPECTED = ("None (this machine), 'local:N' (a LocalCluster of N worker processes, N from 1 to "
             f"{MAX_LOCAL_WORKERS}) or the address of a running Dask scheduler such as 'tcp://HOST:8786'")
_HOST_PORT_SCHEMES = ("tcp", "tls", "ws", "wss")


class ClusterUnavailable(InputError):
    """The chunks cannot run where they were asked to: Dask missing, a bad scheduler string, no scheduler there."""


class ChunkFailed(RunFailed):
    """A chunk's job raised; ``chunk`` is its index and ``__cause__`` the job's exception.

    Parameters
    ----------
    chunk : int
        The index of the chunk that failed.
    error : BaseException
        What the job raised.
    """

    def __init__(self, chunk: int, error: BaseException):
        self.chunk = chunk
        self.error = error
        super().__init__(f"chunk {chunk} failed: {type(error).__name__}: {error}")


@dataclasses.dataclass(frozen=True)
class ChunkStats:
    """What a `run_chunks` call did, for a "time per chunk" line and for sizing a cluster.

    Attributes
    ----------
    chunks : int
        Chunks delivered to ``on_result``.
    wall_seconds : float
        From the first chunk submitted to the last one delivered (s).
    chunk_seconds : tuple of float
        Each delivered chunk's compute time (s), in delivery order: the result's ``"seconds"`` when the
        result is a dict that has one, else the time ``job(i)`` took where it ran.
    indices : tuple of int
        The delivered chunk indices, in delivery order (completion order, not chunk order).
    workers : int
        Worker threads that ran chunks (for a Dask cluster: the most the scheduler reported during the call).
    scheduler : str
        ``"threads"`` for the local pool, ``"local:N"``, or the scheduler's address.
    startup_seconds : float
        Starting the LocalCluster or connecting to the scheduler (s); 0 for the local pool.

    Notes
    -----
    With C = ``chunks``, W = ``workers``, T = ``wall_seconds`` and t_k the
    entries of ``chunk_seconds``, `seconds_per_chunk` is mean(t_k) and
    `overhead_per_chunk` is (W T - sum(t_k)) / C: the worker time per chunk
    spent on anything but the job (scheduling, moving results, the idle
    tail when fewer than W chunks are left).  A cluster of W' workers runs
    C' chunks in about C' (t + overhead) / W'.
    """

    chunks: int
    wall_seconds: float
    chunk_seconds: tuple
    indices: tuple
    workers: int
    scheduler: str
    startup_seconds: float = 0.0

    @property
    def seconds_per_chunk(self) -> float:
        """The mean compute time of a chunk (s); NaN if no chunk ran."""
        return math.fsum(self.chunk_seconds) / self.chunks if self.chunks else math.nan

    @property
    def overhead_per_chunk(self) -> float:
        """Worker time per chunk not spent in the job (s; see Notes); NaN if no chunk ran."""
        if not self.chunks:
            return math.nan
        return (self.workers * self.wall_seconds - math.fsum(self.chunk_seconds)) / self.chunks


def run_chunks(job, chunks, *, scheduler=None, workers: int = 2, on_result, progress=None, key_prefix=None,
               timeout: float = 10.0, processes: bool = False, on_start=None) -> ChunkStats:
    """Run ``job(i)`` for every ``i`` in ``chunks`` and hand each result to ``on_result``.

    Parameters
    ----------
    job : callable
        ``job(i) -> result`` computes chunk ``i``; deterministic, and it raises on a real fault.  For a Dask
        scheduler it and its result must pickle, by reference to importable modules: the worker processes
        import ``rrr_sym`` (and the module defining ``job``) to unpickle it.
    chunks : iterable of int
        The chunk indices to run (distinct, >= 0), submitted in this order.
    scheduler : None or str, optional
        None: a pool of ``workers`` threads in this process.  ``"local:N"``: a Dask LocalCluster of N
        worker processes (1 thread each, no dashboard), closed before returning.  Any other string: the
        address of a running Dask scheduler, e.g. ``"tcp://HOST:8786"``.
    workers : int, optional
        Threads of the local pool (1 to 1024); a Dask scheduler uses its own workers instead.
    on_result : callable
        ``on_result(i, result)``, called in the calling thread once for every finished chunk, in
        completion order.
    progress : callable, optional
        ``progress(done, total, elapsed_s)``, called after every ``on_result``.
    key_prefix : str, optional
        The Dask keys are ``f"{key_prefix}-{i}"``; the default is unique per call, so two studies sharing
        a scheduler never share a key.
    timeout : float, optional
        Seconds to wait for a scheduler address to answer.
    processes : bool, optional
        Without a scheduler: a pool of ``workers`` processes (spawned; they ignore Ctrl-C, which the calling
        process handles) instead of threads.  The compiled loop releases the GIL, but the Python around each
        run holds it, so processes scale better over the cores when the chunks are long; each process
        imports the package and builds its loops once.  ``job`` and its results must then pickle.
    on_start : callable, optional
        ``on_start(workers)``, called once in the calling thread when the workers are there (the pool made,
        the LocalCluster started, the scheduler reached), before the first chunk is submitted; ``workers`` is
        their number of threads.  A caller prints what it is about to run there, so that nothing is printed
        before a scheduler that does not answer is refused.

    Returns
    -------
    ChunkStats
        Chunks delivered, wall time, per-chunk compute time and the workers used.

    Raises
    ------
    ClusterUnavailable
        Dask not installed (the message says ``pip install "rrr_sym[cluster]"``), a scheduler string that
        is neither ``local:N`` nor an address, or no scheduler answering at the address within ``timeout``.
    ChunkFailed
        ``job(i)`` raised (or chunk ``i`` was lost with more worker deaths than Dask retries): the chunks
        not started are cancelled and nothing is delivered after it.
    KeyboardInterrupt
        Ctrl-C: the chunks not started are cancelled, the ones finished are delivered (in the local pool
        the ones running are waited for and delivered too), the cluster is closed and the interrupt
        raised again.
    ValueError
        ``job``, ``chunks``, ``workers``, ``on_result``, ``progress``, ``key_prefix`` or ``timeout`` of
        the wrong kind, before any chunk runs.

    Notes
    -----
    With W worker threads (``workers``, or the cluster's), at most 2 W
    chunks are submitted at a time; the next one is submitted as each
    result is delivered, so memory holds at most 2 W results whatever the
    number of chunks.

    The executor never changes a result: ``on_result`` receives what
    ``job(i)`` returned (for Dask, after a pickle round trip), so where a
    chunk ran cannot change a number.

    A Dask worker process that dies (killed, out of memory) has its chunks
    run again on the other workers, up to Dask's
    ``distributed.scheduler.allowed-failures`` times (3 by default) before
    the chunk counts as failed; a result that arrives twice for one chunk
    is ignored, so every chunk is delivered exactly once.  On a LocalCluster
    the worker deaths are each reported as one line on stderr; Dask's own
    log stays quiet (errors come back as exceptions).

    The worker processes must be able to import ``rrr_sym``.  A
    LocalCluster's processes are spawned from this one and inherit its
    environment (``PYTHONPATH``, ``RRR_SYM_CACHE``) and ``sys.path``; a
    script that uses one needs the ``if __name__ == "__main__":`` guard
    that every spawning program needs.  On a real cluster, install
    ``rrr_sym`` (the same version) on every worker.
    """
    if not callable(job):
        raise InputError(f"job: expected a callable job(i) -> result, got {validate.describe(job)}")
    chunks = _chunk_indices(chunks)
    if scheduler is None:
        workers = validate.integer(workers, "workers", lo=1, hi=MAX_THREADS)
    if not callable(on_result):
        raise InputError(f"on_result: expected a callable on_result(i, result), got {validate.describe(on_result)}")
    if progress is not None and not callable(progress):
        raise InputError(f"progress: expected None or a callable progress(done, total, elapsed_s), "
                         f"got {validate.describe(progress)}")
    if key_prefix is not None and (not isinstance(key_prefix, str) or not key_prefix.strip()):
        raise InputError(f"key_prefix: expected None or a non-empty string, got {validate.describe(key_prefix)}")
    timeout = validate.number(timeout, "timeout", lo=0, lo_open=True, unit=" s")
    delivery = _Delivery(on_result, progress, len(chunks))
    if not isinstance(processes, (bool, np.bool_)):
        raise InputError(f"processes: expected True or False, got {validate.describe(processes)}")
    if on_start is not None and not callable(on_start):
        raise InputError(f"on_start: expected None or a callable on_start(workers), got {validate.describe(on_start)}")
    delivery.on_start = on_start
    if scheduler is None:
        return _run_local(job, chunks, workers, delivery, bool(processes))
    if processes:
        raise InputError("processes: for a run on this machine (scheduler None); a Dask cluster has its own workers")
    where, distributed = _checked_scheduler(scheduler)
    if not chunks:
        return delivery.stats(0, _describe_where(where), 0.0)
    prefix = key_prefix or f"rrr_sym-chunk-{uuid.uuid4().hex}"
    with _dask_quiet():
        started = time.perf_counter()
        with _dask_client(distributed, where, timeout) as client:
            return _run_dask(distributed, client, job, chunks, delivery, prefix, _describe_where(where),
                             time.perf_counter() - started)


def check_scheduler(scheduler) -> None:
    """Check a ``scheduler`` for `run_chunks` without connecting to it: its form, and that Dask can be imported.

    Parameters
    ----------
    scheduler : None or str
        None, ``"local:N"`` or a Dask scheduler address, as `run_chunks` takes it.

    Raises
    ------
    ClusterUnavailable
        The string is neither ``local:N`` (N from 1 to 256) nor an address of a protocol Dask knows with a host
        and a port, or Dask is not installed (the message says ``pip install "rrr_sym[cluster]"``).

    Notes
    -----
    Whether a scheduler answers at the address is only known when
    `run_chunks` connects to it (within its ``timeout``).
    """
    if scheduler is not None:
        _checked_scheduler(scheduler)


def _checked_scheduler(scheduler) -> tuple:
    """``(("local", N) or ("address", text), the distributed module)``, or ClusterUnavailable."""
    where = _parse_scheduler(scheduler)
    distributed = _import_distributed(scheduler)
    if where[0] == "address":
        _check_address(distributed, where[1])
    return where, distributed


def _chunk_indices(chunks) -> list:
    if isinstance(chunks, (str, bytes)) or not hasattr(chunks, "__iter__"):
        raise InputError(f"chunks: expected an iterable of chunk indices (integers >= 0), got {validate.describe(chunks)}")
    out, seen = [], set()
    for k, c in enumerate(chunks):
        i = validate.integer(c, f"chunks[{k}]", lo=0)
        if i in seen:
            raise InputError(f"chunks: expected distinct chunk indices, chunk {i} appears twice")
        seen.add(i)
        out.append(i)
    return out


def _timed_call(job, i):
    """``(seconds, job(i))``, the time measured where the chunk runs."""
    start = time.perf_counter()
    result = job(i)
    return time.perf_counter() - start, result


def _result_seconds(result, measured: float) -> float:
    seconds = result.get("seconds") if isinstance(result, dict) else None
    if isinstance(seconds, numbers.Real) and not isinstance(seconds, bool) and math.isfinite(seconds) and seconds >= 0:
        return float(seconds)
    return measured


class _Delivery:
    """Hands results to ``on_result`` once per chunk, calls ``progress``, and keeps the figures for `ChunkStats`."""

    def __init__(self, on_result, progress, total: int):
        self.on_result, self.progress, self.total = on_result, progress, total
        self.on_start = None
        self.indices, self.seconds = [], []
        self.delivered = set()
        self.started = time.perf_counter()
        self.last = self.started

    def start(self, workers: int):
        if self.on_start is not None:
            self.on_start(workers)
        self.started = self.last = time.perf_counter()

    def __call__(self, i: int, measured: float, result) -> None:
        if i in self.delivered:
            return  # a second result for a chunk that ran twice (its first worker was lost after finishing it)
        self.delivered.add(i)   # before on_result: a chunk whose on_result raised is not handed over again
        self.indices.append(i)
        self.seconds.append(_result_seconds(result, measured))
        self.on_result(i, result)
        self.last = time.perf_counter()
        if self.progress is not None:
            self.progress(len(self.delivered), self.total, self.last - self.started)

    def stats(self, workers: int, scheduler: str, startup: float) -> ChunkStats:
        return ChunkStats(chunks=len(self.indices), wall_seconds=self.last - self.started,
                          chunk_seconds=tuple(self.seconds), indices=tuple(self.indices), workers=workers,
                          scheduler=scheduler, startup_seconds=startup)


def _run_local(job, chunks: list, workers: int, deliver: _Delivery, processes: bool) -> ChunkStats:
    window = WINDOW_PER_WORKER * workers
    if processes:
        try:
            pickle.dumps(job)
        except Exception as exc:  # noqa: BLE001  (whatever pickling raises: the job cannot travel)
            raise InputError(f"job: cannot be pickled for worker processes ({type(exc).__name__}: {exc})") from None
        pool = concurrent.futures.ProcessPoolExecutor(max_workers=workers, initializer=ignore_interrupts,
                                                      mp_context=multiprocessing.get_context("spawn"))
    else:
        pool = concurrent.futures.ThreadPoolExecutor(max_workers=workers, thread_name_prefix="rrr_sym-chunk")
    pending = {}   # future -> chunk index, at most `window` of them
    todo = iter(chunks)

    def fill():
        for i in todo:
            pending[pool.submit(_timed_call, job, i)] = i
            if len(pending) >= window:
                break

    try:
        deliver.start(workers)
        fill()
        while pending:
            done, _ = concurrent.futures.wait(pending, return_when=concurrent.futures.FIRST_COMPLETED)
            for future in sorted(done, key=pending.__getitem__):
                i = pending.pop(future)
                error = future.exception()
                if error is not None:
                    raise ChunkFailed(i, error) from error
                deliver(i, *future.result())
            fill()
    except KeyboardInterrupt:
        for future in pending:
            future.cancel()
        running = [f for f in pending if not f.cancelled()]
        concurrent.futures.wait(running)   # chunks are short: what has started is finished and kept
        for future in sorted(running, key=pending.__getitem__):
            if future.exception() is None:
                deliver(pending[future], *future.result())
        raise
    finally:
        for future in pending:
            future.cancel()
        pool.shutdown(wait=True)
    return deliver.stats(workers, "processes" if processes else "threads", 0.0)


def _parse_scheduler(scheduler) -> tuple:
    """``("local", N)`` or ``("address", text)``; ClusterUnavailable for anything else."""
    if not isinstance(scheduler, str):
        raise ClusterUnavailable(f"scheduler: expected {_EXPECTED}, got {validate.describe(scheduler)}")
    text = scheduler.strip()
    if text.lower().startswith("local"):
        m = re.fullmatch(r"local:(\d{1,4})", text)
        if m is None or not 1 <= int(m[1]) <= MAX_LOCAL_WORKERS:
            raise ClusterUnavailable(f"scheduler {scheduler!r}: expected 'local:N' with N an integer from 1 to "
                                     f"{MAX_LOCAL_WORKERS} (the worker processes of a LocalCluster), or the address "
                                     "of a running Dask scheduler such as 'tcp://HOST:8786'")
        return "local", int(m[1])
    if not text or any(c.isspace() for c in text):
        raise ClusterUnavailable(f"scheduler {scheduler!r}: expected {_EXPECTED}")
    return "address", text


def _describe_where(where: tuple) -> str:
    return f"local:{where[1]}" if where[0] == "local" else where[1]


def _import_distributed(scheduler):
    try:
        import distributed
    except ImportError as exc:
        raise ClusterUnavailable(f"scheduler {scheduler!r}: running chunks on a Dask cluster needs dask.distributed, "
                                 f"which cannot be imported ({exc}); install it with: {INSTALL_HINT}") from None
    return distributed


def _check_address(distributed, address: str) -> None:
    """A scheme Dask knows and, for the network ones, a host and a port: before any connection attempt."""
    from distributed.comm.addressing import parse_address, parse_host_port
    from distributed.comm.registry import backends

    try:
        scheme, location = parse_address(address)
    except ValueError as exc:
        raise ClusterUnavailable(f"scheduler {address!r}: not a scheduler address ({exc}); expected {_EXPECTED}") from None
    if scheme not in backends:
        raise ClusterUnavailable(f"scheduler {address!r}: unknown protocol {scheme!r}, expected one of "
                                 f"{', '.join(sorted(backends))} (e.g. 'tcp://HOST:8786'), or 'local:N'")
    if scheme in _HOST_PORT_SCHEMES:
        try:
            host, port = parse_host_port(location)
        except ValueError as exc:
            raise ClusterUnavailable(f"scheduler {address!r}: expected {scheme}://HOST:PORT ({exc})") from None
        if not host or not 1 <= int(port) <= 65535:
            raise ClusterUnavailable(f"scheduler {address!r}: expected {scheme}://HOST:PORT with a host and a port "
                                     "from 1 to 65535")


@contextlib.contextmanager
def environment_kept():
    """Inside the block a LocalCluster may set variables for its workers in this process' environment
    (``OMP_NUM_THREADS=1``, ``MKL_NUM_THREADS``, ``OPENBLAS_NUM_THREADS``, ``PYTHONHASHSEED``, ...); on the way
    out the environment is as it was, so that the programs this process starts later (and their numbers: a
    single-thread BLAS sums in another order) are not changed by a study that ran on a LocalCluster."""
    before = dict(os.environ)
    try:
        yield
    finally:
        for key in [k for k in os.environ if k not in before]:
            del os.environ[key]
        for key, value in before.items():
            if os.environ.get(key) != value:
                os.environ[key] = value


@contextlib.contextmanager
def _dask_client(distributed, where: tuple, timeout: float):
    """A Client on a fresh LocalCluster (closed at the end, this process' environment restored) or on the
    scheduler at an address."""
    if where[0] == "local":
        n = where[1]
        with environment_kept():
            try:
                cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                                   dashboard_address=None, silence_logs=logging.CRITICAL,
                                                   # its HTTP server (health, metrics) on any free port of this
                                                   # machine only: no "port 8787 is in use" warning
                                                   scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
            except (OSError, RuntimeError, TimeoutError) as exc:
                raise ClusterUnavailable(f"scheduler 'local:{n}': could not start a LocalCluster of {n} worker "
                                         f"processes: {exc}") from None
            try:
                client = distributed.Client(cluster, set_as_default=False, timeout=timeout)
                try:
                    yield client
                finally:
                    client.close()
            finally:
                cluster.close()
        return
    address = where[1]
    try:
        client = distributed.Client(address, set_as_default=False, timeout=timeout)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ClusterUnavailable(f"scheduler {address!r}: no Dask scheduler answered within {timeout:g} s ({exc}); "
                                 "expected the address of a running scheduler such as 'tcp://HOST:8786'") from None
    try:
        yield client
    finally:
        client.close()


def _shipped_job(distributed, client, job):
    """The job as the chunks' tasks take it: itself when it is small, else a future of a copy on every worker.

    A small job travels inside every chunk's task, so the scheduler places
    each chunk on any free worker; a large one is scattered to every worker
    once (a single copy held by one worker would draw every chunk to it).
    """
    try:
        size = len(distributed.protocol.pickle.dumps(job))
    except Exception as exc:   # pickle raises many types (PicklingError, TypeError, AttributeError ...)
        raise InputError(f"job: cannot be pickled for the Dask workers ({type(exc).__name__}: {exc}); expected an "
                         "instance of a class defined at the top level of an importable module") from None
    if size <= EMBED_JOB_BYTES:
        return job
    return client.scatter(job, broadcast=True, hash=False)


def _run_dask(distributed, client, job, chunks: list, deliver: _Delivery, prefix: str, where: str,
              startup: float) -> ChunkStats:
    job_future = _shipped_job(distributed, client, job)
    live = {}      # key -> future, submitted and not yet delivered
    index = {}     # key -> chunk index
    todo = iter(chunks)
    completed = distributed.as_completed(loop=client.loop)
    threads = max(1, sum(client.nthreads().values()))
    most_threads, asked = threads, time.perf_counter()

    def submit(n: int) -> None:
        for _ in range(n):
            i = next(todo, None)
            if i is None:
                return
            future = client.submit(_timed_call, job_future, i, key=f"{prefix}-{i}", pure=False)
            live[future.key], index[future.key] = future, i
            completed.add(future)

    def outcome(future):
        i = index[future.key]
        if future.status == "cancelled":
            raise ClusterUnavailable(f"scheduler {where!r}: chunk {i} was cancelled on the cluster (the scheduler "
                                     "restarted or the connection to it was lost)")
        if future.status == "error":
            error = future.exception()
            raise ChunkFailed(i, error) from error
        try:
            return future.result()
        except OSError:  # finished, but its result went with the connection (distributed's CommClosedError too)
            raise ClusterUnavailable(f"scheduler {where!r}: chunk {i} was lost on the cluster (the scheduler "
                                     "restarted or the connection to it was lost)") from None

    try:
        deliver.start(threads)
        submit(WINDOW_PER_WORKER * threads)
        for future in completed:
            if live.pop(future.key, None) is None:
                continue   # already delivered: the same future reported twice
            deliver(index[future.key], *outcome(future))
            future.release()
            if time.perf_counter() - asked > WINDOW_REFRESH_SECONDS:
                threads, asked = max(1, sum(client.nthreads().values())), time.perf_counter()
                most_threads = max(most_threads, threads)
            submit(WINDOW_PER_WORKER * threads - len(live))
    except KeyboardInterrupt:
        finished = [f for f in live.values() if f.status == "finished"]
        client.cancel([f for f in live.values() if f.status != "finished"])
        for future in sorted(finished, key=lambda f: index[f.key]):
            live.pop(future.key)
            deliver(index[future.key], *future.result())
        raise
    finally:
        if live:
            client.cancel(list(live.values()))
        if job_future is not job:
            job_future.release()
    return deliver.stats(most_threads, where, startup)


class _WorkerDeathNotice(logging.Handler):
    """One line on stderr for each worker process the nannies of a LocalCluster see die."""

    def emit(self, record):
        message = record.getMessage()
        if message.startswith("Worker process") and ("killed by signal" in message or "exited with status" in message):
            print(f"dask: {message}; its chunks run again on the other workers", file=sys.stderr, flush=True)


@contextlib.contextmanager
def _dask_quiet():
    """Dask's log handlers show only critical records inside the block, and worker deaths as one line each."""
    logger = logging.getLogger("distributed")
    handlers = [(h, h.level) for h in logger.handlers if isinstance(h, logging.StreamHandler)]
    for handler, _ in handlers:
        handler.setLevel(logging.CRITICAL)
    nanny = logging.getLogger("distributed.nanny")
    notice = _WorkerDeathNotice(logging.INFO)
    nanny.addHandler(notice)
    try:
        yield
    finally:
        nanny.removeHandler(notice)
        for handler, level in handlers:
            handler.setLevel(level)
