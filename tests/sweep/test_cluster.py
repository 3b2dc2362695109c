"""The executors of a study (`rrr_sym._cluster.run_chunks`): a local thread pool and Dask distributed.

Every test checks deliveries against what chunk i must hold, drawn here from
its own seeded generator, and counts them: each chunk exactly once, whatever
ran it, however it was interrupted.  One LocalCluster of 2 worker processes
serves every test that needs a running cluster (it is reached by its
``tcp://`` address, as a real cluster would be).
"""
from __future__ import annotations

import json
import logging
import math
import multiprocessing
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from rrr_sym import _cluster
from rrr_sym._cluster import ChunkFailed, ClusterUnavailable, check_scheduler, run_chunks

from cluster_jobs import ToyJob
from references import ROOT

#: Whole processes and cluster runs: left out of the quick tier (`-m "not slow"`).
pytestmark = pytest.mark.slow

HINT = 'pip install "rrr_sym[cluster]"'
HERE = ROOT / "tests"  # where cluster_jobs.py is, for the PYTHONPATH of the scheduler and worker processes


def values(i, size=5):
    return np.random.default_rng([2026, i]).standard_normal(size)


def refuse_to_connect(monkeypatch):
    """Fail the test if a Dask client connects or a LocalCluster starts: for what must be decided without either."""
    try:
        import distributed
    except ImportError:
        return   # without Dask nothing can connect

    def connect(*args, **kwargs):
        raise AssertionError("a Dask scheduler was contacted or a LocalCluster started")

    monkeypatch.setattr(distributed, "Client", connect)
    monkeypatch.setattr(distributed, "LocalCluster", connect)


class Recorder:
    """on_result and progress for run_chunks: what was delivered, in which thread, and the progress calls."""

    def __init__(self, interrupt_at=None, on_delivery=None):
        self.results, self.order, self.threads, self.progress_calls = {}, [], set(), []
        self.interrupt_at = interrupt_at
        self.on_delivery = on_delivery
        self.duplicates = []

    def on_result(self, i, result):
        self.threads.add(threading.get_ident())
        if i in self.results:
            self.duplicates.append(i)
        self.results[i] = result
        self.order.append(i)
        if self.on_delivery is not None:
            self.on_delivery(i, result)
        if self.interrupt_at is not None and len(self.order) == self.interrupt_at:
            raise KeyboardInterrupt

    def progress(self, done, total, elapsed):
        self.progress_calls.append((done, total, elapsed))

    def check_complete(self, chunks, size=5):
        assert self.duplicates == []
        assert sorted(self.order) == sorted(chunks)
        for i in chunks:
            np.testing.assert_array_equal(self.results[i]["values"], values(i, size))
        assert [c[:2] for c in self.progress_calls] == [(k, len(chunks)) for k in range(1, len(chunks) + 1)]
        elapsed = [c[2] for c in self.progress_calls]
        assert elapsed == sorted(elapsed) and elapsed[0] >= 0


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed", reason="Dask distributed is not installed (the cluster extra)")
    from rrr_sym._cluster import environment_kept

    # the nannies set OMP_NUM_THREADS=1 and the like in this process: not for the commands later tests start
    # its HTTP server on a free port, as run_chunks' own LocalCluster: a second test run beside this one finds
    # port 8787 taken
    with environment_kept(), distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                                      dashboard_address=None, silence_logs=logging.ERROR,
                                                      scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}) as cluster:
        yield cluster


def test_local_threads_deliver_every_chunk_once_in_the_calling_thread():
    chunks = [5, 0, 7, 2, 9, 1, 3]
    rec = Recorder()
    stats = run_chunks(ToyJob(sleep=0.01), chunks, workers=3, on_result=rec.on_result, progress=rec.progress)
    rec.check_complete(chunks)
    assert rec.threads == {threading.get_ident()}
    assert {r["pid"] for r in rec.results.values()} == {os.getpid()}
    assert stats.chunks == 7 and stats.workers == 3 and stats.scheduler == "threads"
    assert list(stats.indices) == rec.order
    # the result's own "seconds" is the chunk's time where it has one
    assert list(stats.chunk_seconds) == [0.25 + i for i in rec.order]
    assert stats.seconds_per_chunk == pytest.approx(0.25 + np.mean(chunks))


def test_local_threads_measure_a_chunk_without_seconds():
    def job(i):
        time.sleep(0.05)
        return {"values": values(i)}

    stats = run_chunks(job, range(3), workers=1, on_result=lambda i, r: None)
    # each chunk's own time, measured where it ran: at least its sleep, and (one worker) the three fit in the wall time
    assert all(s >= 0.05 for s in stats.chunk_seconds)
    assert stats.wall_seconds >= math.fsum(stats.chunk_seconds) >= 0.15
    assert stats.overhead_per_chunk == pytest.approx(stats.wall_seconds / 3 - np.mean(stats.chunk_seconds))


def test_local_threads_keep_at_most_two_chunks_per_worker_in_flight():
    # fast chunks, a slow consumer: the results that wait for it are bounded by the window, not by the study
    lock, started, peak = threading.Lock(), [], [0]
    rec = Recorder(on_delivery=lambda i, result: time.sleep(0.01))

    def job(i):
        with lock:
            started.append(i)
            peak[0] = max(peak[0], len(started) - len(rec.order))
        return {"values": values(i)}

    run_chunks(job, range(40), workers=2, on_result=rec.on_result, progress=rec.progress)
    rec.check_complete(list(range(40)))
    assert 3 <= peak[0] <= 4, f"{peak[0]} chunks were started and not delivered, expected 2 per worker"


def test_a_failing_chunk_is_named_and_stops_the_local_study():
    rec = Recorder()
    with pytest.raises(ChunkFailed, match=r"^chunk 3 failed: ValueError: a toy failure in chunk 3$") as info:
        run_chunks(ToyJob(sleep=0.02, fail_on=3), range(40), workers=2, on_result=rec.on_result)
    assert info.value.chunk == 3 and isinstance(info.value.__cause__, ValueError)
    assert 3 not in rec.results
    assert len(rec.order) <= 3 + 4   # the chunks before it, and at most the window of chunks around it
    n = len(rec.order)
    time.sleep(0.1)
    assert len(rec.order) == n       # nothing delivered after the error


def test_ctrl_c_in_local_mode_delivers_the_chunks_in_flight_and_starts_no_more():
    lock, started = threading.Lock(), []

    def job(i):
        with lock:
            started.append(i)
        time.sleep(0.1)
        return {"values": values(i)}

    rec = Recorder(interrupt_at=1)
    with pytest.raises(KeyboardInterrupt):
        run_chunks(job, range(20), workers=2, on_result=rec.on_result, progress=rec.progress)
    # every chunk that started was delivered (the first one's delivery was the interrupt), none twice, and no
    # chunk beyond the first window started
    assert rec.duplicates == []
    assert sorted(rec.order) == sorted(started)
    assert 2 <= len(started) <= 4 and max(started) <= 3
    for i in rec.order:
        np.testing.assert_array_equal(rec.results[i]["values"], values(i))


def interrupt_when(event: threading.Event) -> threading.Thread:
    """SIGINT to this process, as Ctrl-C sends it (Python raises it in the main thread), once ``event`` is set.

    The signal comes from a thread of its own, so it finds the main thread waiting for chunks.
    """
    def send():
        if event.wait(120):   # a guard against a hang, not a measure
            os.kill(os.getpid(), signal.SIGINT)

    thread = threading.Thread(target=send, daemon=True)
    thread.start()
    return thread


@pytest.mark.parametrize("where", ["threads", "cluster"])
def test_a_real_ctrl_c_while_waiting_stops_the_study_and_keeps_what_finished(where, request):
    scheduler = None if where == "threads" else request.getfixturevalue("cluster").scheduler_address
    two_delivered = threading.Event()
    rec = Recorder(on_delivery=lambda i, result: two_delivered.set() if len(rec.order) >= 2 else None)
    with pytest.raises(KeyboardInterrupt):
        sender = interrupt_when(two_delivered)
        run_chunks(ToyJob(sleep=0.1), range(40), scheduler=scheduler, workers=2, on_result=rec.on_result)
        time.sleep(5)   # not reached if the interrupt came during the run
    sender.join()
    assert rec.duplicates == [] and 2 <= len(rec.order) < 20
    for i in rec.order:
        np.testing.assert_array_equal(rec.results[i]["values"], values(i))


def test_dask_at_an_address_gives_the_local_results(cluster):
    chunks = list(range(12))
    local, remote = Recorder(), Recorder()
    run_chunks(ToyJob(sleep=0.05), chunks, workers=2, on_result=local.on_result, progress=local.progress)
    stats = run_chunks(ToyJob(sleep=0.05), chunks, scheduler=cluster.scheduler_address, on_result=remote.on_result,
                       progress=remote.progress, key_prefix="test-address")
    remote.check_complete(chunks)
    assert remote.threads == {threading.get_ident()}
    for i in chunks:
        assert remote.results[i]["values"].tobytes() == local.results[i]["values"].tobytes()
    pids = {r["pid"] for r in remote.results.values()}
    assert os.getpid() not in pids and len(pids) == 2   # both workers ran chunks from the start
    assert stats.scheduler == cluster.scheduler_address and stats.workers == 2 and stats.chunks == 12
    assert stats.startup_seconds > 0   # connecting to the scheduler is measured


def test_dask_keeps_at_most_two_chunks_per_worker_in_flight(cluster):
    delivered = {}

    def slow_consumer(i, result):
        delivered[i] = time.time()
        time.sleep(0.04)

    rec = Recorder(on_delivery=slow_consumer)
    run_chunks(ToyJob(), range(24), scheduler=cluster.scheduler_address, on_result=rec.on_result,
               progress=rec.progress)
    rec.check_complete(list(range(24)))
    started = {i: r["started"] for i, r in rec.results.items()}
    in_flight = [sum(started[j] <= started[k] < delivered[j] for j in started) for k in started]
    assert 3 <= max(in_flight) <= 4, f"{max(in_flight)} chunks started and not delivered, expected 2 per worker"


def test_a_large_job_is_sent_to_every_worker_once(cluster):
    ballast = np.ones(2 * _cluster.EMBED_JOB_BYTES // 8)
    rec = Recorder()
    run_chunks(ToyJob(sleep=0.05, ballast=ballast), range(8), scheduler=cluster.scheduler_address,
               on_result=rec.on_result, progress=rec.progress)
    rec.check_complete(list(range(8)))
    assert len({r["pid"] for r in rec.results.values()}) == 2


def test_a_job_that_cannot_be_pickled_is_refused_for_dask(cluster):
    lock = threading.Lock()
    with pytest.raises(ValueError, match=r"^job: cannot be pickled for the Dask workers \(TypeError: .*lock"):
        run_chunks(lambda i: lock, range(3), scheduler=cluster.scheduler_address, on_result=pytest.fail)


def test_a_killed_worker_process_loses_no_chunk_and_repeats_none(cluster, capfd):
    import distributed

    with distributed.Client(cluster.scheduler_address, set_as_default=False) as client:
        pids = set(client.run(os.getpid).values())
        assert len(pids) == 2
        killed = []

        def kill_one(i, result):
            if not killed:   # the worker that finished this chunk has already started its next ones
                killed.append(result["pid"])
                os.kill(result["pid"], signal.SIGKILL)

        rec = Recorder(on_delivery=kill_one)
        chunks = list(range(16))
        run_chunks(ToyJob(sleep=0.15), chunks, scheduler=cluster.scheduler_address, on_result=rec.on_result,
                   progress=rec.progress)
        rec.check_complete(chunks)
        assert killed and killed[0] in pids
        after_kill = [r["pid"] for i, r in rec.results.items() if rec.order.index(i) > 0]
        assert killed[0] not in after_kill[3:]   # the rest ran on the survivor or the restarted worker
        client.wait_for_workers(2, timeout=60)   # the nanny restarts it: the next tests have two workers again
    err = capfd.readouterr().err
    assert f"Worker process {killed[0]} was killed by signal 9" in err
    assert "Traceback" not in err and "distributed.scheduler - WARNING" not in err


def test_a_lost_scheduler_stops_the_study_naming_it(tmp_path):
    """A scheduler and a worker in processes of their own (as on a real cluster); the scheduler is killed mid-study."""
    pytest.importorskip("distributed", reason="Dask distributed is not installed (the cluster extra)")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE)] + sys.path))
    quiet = dict(env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    file = tmp_path / "scheduler.json"
    scheduler = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                                  "--port", "0", "--no-dashboard", "--scheduler-file", str(file)], **quiet)
    worker = None
    try:
        for _ in range(200):
            if file.is_file() and file.stat().st_size:
                break
            time.sleep(0.1)
        address = json.loads(file.read_text())["address"]
        worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                                   "--no-nanny", "--no-dashboard"], **quiet)
        def kill_the_scheduler(i, result):
            if len(rec.order) == 2:
                scheduler.kill()

        rec = Recorder(on_delivery=kill_the_scheduler)
        # a chunk in flight is cancelled, or its result is lost with the connection, depending on when the kill lands
        with pytest.raises(ClusterUnavailable, match=rf"^scheduler '{address}': chunk \d+ was (cancelled|lost) on the "
                                                     r"cluster \(the scheduler restarted or the connection to it was lost\)"):
            run_chunks(ToyJob(sleep=0.1), range(40), scheduler=address, on_result=rec.on_result, timeout=20)
        assert rec.duplicates == [] and len(rec.order) < 40   # it stopped, well before the study's end
    finally:
        for process in (worker, scheduler):
            if process is not None:
                process.kill()
                process.wait()


def test_a_failing_chunk_is_named_and_stops_the_dask_study(cluster):
    rec = Recorder()
    with pytest.raises(ChunkFailed, match=r"^chunk 3 failed: ValueError: a toy failure in chunk 3$") as info:
        run_chunks(ToyJob(sleep=0.02, fail_on=3), range(40), scheduler=cluster.scheduler_address,
                   on_result=rec.on_result)
    assert info.value.chunk == 3 and isinstance(info.value.__cause__, ValueError)
    # the study stops there: chunk 3 is not delivered, nor are the chunks never submitted (how many others were
    # done by then depends on how fast the workers ran: under load one worker may finish several chunks before the
    # other's failure arrives), and nothing is delivered after the failure is raised
    assert 3 not in rec.results and len(rec.order) < 39 and rec.duplicates == []
    n = len(rec.order)
    time.sleep(0.1)
    assert len(rec.order) == n


def test_local_n_starts_a_cluster_and_closes_it_on_ctrl_c():
    pytest.importorskip("distributed", reason="Dask distributed is not installed (the cluster extra)")
    before = set(multiprocessing.active_children())
    rec = Recorder(interrupt_at=2)
    with pytest.raises(KeyboardInterrupt):
        run_chunks(ToyJob(sleep=0.1), range(30), scheduler="local:1", on_result=rec.on_result)
    assert rec.duplicates == [] and 2 <= len(rec.order) <= 4
    for i in rec.order:
        np.testing.assert_array_equal(rec.results[i]["values"], values(i))
    assert len({r["pid"] for r in rec.results.values()}) == 1
    leftover = [p for p in multiprocessing.active_children() if p not in before]
    assert leftover == [], f"worker processes still running after the interrupt: {leftover}"


@pytest.mark.parametrize("scheduler, expected", [
    ("local:0", r"'local:0': expected 'local:N' with N an integer from 1 to 256"),
    ("local:300", r"'local:300': expected 'local:N'"),
    ("local:two", r"'local:two': expected 'local:N'"),
    ("local", r"'local': expected 'local:N'"),
    ("", r"'': expected None \(this machine\), 'local:N'"),
    ("tcp://my host:8786", r"'tcp://my host:8786': expected None"),
    ("tcp://127.0.0.1", r"'tcp://127.0.0.1': expected tcp://HOST:PORT \(missing port"),
    ("tcp://127.0.0.1:0", r"'tcp://127.0.0.1:0': expected tcp://HOST:PORT with a host and a port from 1 to 65535"),
    ("gopher://host:70", r"'gopher://host:70': unknown protocol 'gopher', expected one of .*tcp"),
    (8786, r"scheduler: expected None \(this machine\).*got 8786"),
])
def test_a_bad_scheduler_is_refused_before_anything_runs(scheduler, expected, monkeypatch):
    if isinstance(scheduler, str) and "://" in scheduler:
        pytest.importorskip("distributed", reason="Dask distributed is not installed (the cluster extra)")
    refuse_to_connect(monkeypatch)
    ran = []
    with pytest.raises(ClusterUnavailable, match=expected):
        run_chunks(ToyJob(), range(3), scheduler=scheduler, on_result=lambda i, r: ran.append(i))
    assert ran == []
    with pytest.raises(ClusterUnavailable, match=expected):
        check_scheduler(scheduler)


def test_check_scheduler_accepts_what_run_chunks_takes_without_connecting(monkeypatch):
    pytest.importorskip("distributed", reason="Dask distributed is not installed (the cluster extra)")
    refuse_to_connect(monkeypatch)
    for scheduler in (None, "local:1", "local:256", "tcp://127.0.0.1:1", "127.0.0.1:8786", "tls://host.example:8786"):
        check_scheduler(scheduler)


def test_an_unreachable_scheduler_fails_in_seconds_naming_it(monkeypatch):
    distributed = pytest.importorskip("distributed", reason="Dask distributed is not installed (the cluster extra)")
    client, timeouts = distributed.Client, []

    def client_within(*args, timeout, **kwargs):
        timeouts.append(timeout)
        return client(*args, timeout=timeout, **kwargs)

    monkeypatch.setattr(distributed, "Client", client_within)
    with pytest.raises(ClusterUnavailable, match=r"^scheduler 'tcp://127.0.0.1:1': no Dask scheduler answered "
                                                 r"within 2 s .*expected the address of a running scheduler"):
        run_chunks(ToyJob(), range(3), scheduler="tcp://127.0.0.1:1", on_result=print, timeout=2)
    assert timeouts == [2]   # the connection was given the 2 s asked for, and its failure ended the call


def test_without_dask_a_scheduler_names_the_extra_and_the_local_path_works(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)   # `import distributed` raises ImportError
    for scheduler in ("local:2", "tcp://127.0.0.1:8786"):
        with pytest.raises(ClusterUnavailable, match=rf"scheduler '{scheduler}': .*needs dask.distributed.*"
                                                     r"install it with: pip install \"rrr_sym\[cluster\]\""):
            run_chunks(ToyJob(), range(3), scheduler=scheduler, on_result=print)
        with pytest.raises(ClusterUnavailable, match=r"install it with: pip install \"rrr_sym\[cluster\]\""):
            check_scheduler(scheduler)
    check_scheduler(None)
    rec = Recorder()
    run_chunks(ToyJob(), range(4), on_result=rec.on_result, progress=rec.progress)
    rec.check_complete(list(range(4)))
    assert _cluster.INSTALL_HINT == HINT


def test_the_module_imports_without_dask():
    code = ("import sys; sys.modules['distributed'] = None; sys.modules['dask'] = None\n"
            "import rrr_sym._cluster as c\n"
            "got = []\n"
            "c.run_chunks(lambda i: i * i, range(5), on_result=lambda i, r: got.append((i, r)))\n"
            "print(sorted(got))")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == str([(i, i * i) for i in range(5)])


@pytest.mark.parametrize("kwargs, expected", [
    (dict(job=None), r"^job: expected a callable job\(i\) -> result, got None"),
    (dict(chunks=[0, 1, 1]), r"^chunks: expected distinct chunk indices, chunk 1 appears twice"),
    (dict(chunks=[0, -1]), r"^chunks\[1\]: expected an integer >= 0, got -1"),
    (dict(chunks=[0, 1.5]), r"^chunks\[1\]: expected an integer, got 1.5"),
    (dict(chunks="012"), r"^chunks: expected an iterable of chunk indices"),
    (dict(chunks=3), r"^chunks: expected an iterable of chunk indices"),
    (dict(workers=0), r"^workers: expected an integer >= 1 and <= 1024, got 0"),
    (dict(workers=1025), r"^workers: expected an integer >= 1 and <= 1024, got 1025"),
    (dict(workers=True), r"^workers: expected an integer, got True"),
    (dict(workers=float("nan")), r"^workers: expected an integer, got nan"),
    (dict(on_result=None), r"^on_result: expected a callable"),
    (dict(progress="yes"), r"^progress: expected None or a callable"),
    (dict(key_prefix=""), r"^key_prefix: expected None or a non-empty string"),
    (dict(timeout=float("inf")), r"^timeout: expected a finite number, got inf"),
    (dict(timeout=0), r"^timeout: .*> 0"),
])
def test_bad_arguments_are_refused_naming_them(kwargs, expected):
    args = dict(job=ToyJob(), chunks=range(3), on_result=lambda i, r: None)
    args.update(kwargs)
    with pytest.raises(ValueError, match=expected):
        run_chunks(args.pop("job"), args.pop("chunks"), **args)


def test_no_chunks_run_nothing():
    stats = run_chunks(ToyJob(), [], on_result=pytest.fail)
    assert stats.chunks == 0 and stats.indices == () and np.isnan(stats.seconds_per_chunk)


def test_a_second_result_for_a_chunk_is_not_delivered_again():
    rec = Recorder()
    deliver = _cluster._Delivery(rec.on_result, rec.progress, 2)
    deliver(0, 0.1, {"values": values(0)})
    deliver(0, 0.1, {"values": values(0) + 1})    # a rerun's copy arriving late
    deliver(1, 0.1, {"values": values(1)})
    rec.check_complete([0, 1])


# ----------------------------------------------------------------------------- a real study's chunks

#: 80 runs of the seed arm's default 3 s move: payload x model error x controller, 10 chunks of 8 runs.
STUDY = """
[axes]
payload = {from = 0, to = 1.5, num = 10}
model_error = {values = [-0.3, -0.1, 0.1, 0.3]}
controller = {values = ["ctc", "pdg"]}
"""


@pytest.fixture(scope="module")
def local_study(tmp_path_factory):
    """A real study of the seed arm run through `rrr_sym.sweep.run` on this process' threads, and its file."""
    pytest.importorskip("pandas", reason="pandas is not installed (the sweep extra)")
    from rrr_sym import sweep

    tmp = tmp_path_factory.mktemp("study")
    (tmp / "study.toml").write_text(STUDY)
    study = sweep.read_study(tmp / "study.toml", out=tmp / "local", chunk_size=8)
    return tmp, sweep.run(study, workers=2)


def test_a_study_on_the_cluster_gives_the_table_of_the_local_run(cluster, local_study):
    import pandas.testing

    from rrr_sym import sweep

    tmp, local = local_study
    study = sweep.read_study(tmp / "study.toml", out=tmp / "dask", chunk_size=8)
    assert study.chunks == 10 and set(local.table["status"]) == {"ok"}
    result = sweep.run(study, scheduler=cluster.scheduler_address)
    assert result.computed == study.chunks
    pandas.testing.assert_frame_equal(result.table, local.table, check_exact=True)


def test_a_study_survives_a_killed_worker_with_every_row_once(cluster, local_study):
    import distributed
    import pandas.testing

    from rrr_sym import sweep

    tmp, local = local_study
    study = sweep.read_study(tmp / "study.toml", out=tmp / "killed", chunk_size=8)
    with distributed.Client(cluster.scheduler_address, set_as_default=False) as client:
        pids = list(client.run(os.getpid).values())
        calls = []

        def progress(done, total, elapsed):
            calls.append(done)
            if len(calls) == 2:   # after the first chunk: both workers hold chunks of the window, one dies
                os.kill(pids[0], signal.SIGKILL)

        result = sweep.run(study, scheduler=cluster.scheduler_address, progress=progress)
        client.wait_for_workers(2, timeout=60)
        assert pids[0] not in client.run(os.getpid).values()   # the worker really died (and was restarted)
    assert result.table["run"].tolist() == list(range(study.runs))
    assert sorted(p.name for p in (study.out / "chunks").iterdir()) == \
        [f"chunk-{i:06d}.parquet" for i in range(study.chunks)]
    pandas.testing.assert_frame_equal(result.table, local.table, check_exact=True)


def test_a_local_cluster_leaves_the_environment_as_it_was():
    """A LocalCluster's nannies set OMP_NUM_THREADS=1 and the like in the calling process for their workers; a
    study run on one must not leave them to the programs started afterwards (a single-thread BLAS sums in
    another order, and an ill-conditioned estimate then changes)."""
    pytest.importorskip("distributed", reason="Dask distributed is not installed (the cluster extra)")
    before = dict(os.environ)
    delivered = []
    run_chunks(ToyJob(), [0, 1], scheduler="local:1", on_result=lambda i, result: delivered.append(i))
    assert sorted(delivered) == [0, 1]
    assert dict(os.environ) == before
