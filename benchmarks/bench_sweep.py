"""Robustness studies at scale: a 100 x 100 payload x model-error grid of the default task, locally and on Dask.

Run: python benchmarks/bench_sweep.py [--quick]

The study is the simulate command's default task (the seed arm's 3 s quintic
move under CTC, Kp = 400, Kd = 40, RK4 at 1 kHz) simulated for 3 s, over a
grid of 100 payloads (0 to 1 kg, on the plant only) and 100 model errors
(-30 % to +30 % of every link mass and inertia in the controller's model):
10 000 runs.  In the same process:

1. the study through `rrr_sym.sweep.run` on this machine (two threads, as
   the command runs a study of this size; and two worker processes), from
   an empty output folder to the written table, summary and figures (the
   compiled loop is built once before, by a two-run study of the same
   structure, so that the figure is the runs' and not the C compiler's);
2. the reference: `ClosedLoop.run_many` over the same number of payloads, the
   way to sweep a plant without this module (a loop with the plant's
   parameters as inputs and the controller's folded); and the same loop the
   study builds (its parameters as `ParameterMap` inputs), called bare from
   two threads with no table, chunk files or summary;
3. the same study on a Dask cluster of two single-thread worker processes on
   this machine (``dask scheduler`` and ``dask worker`` in processes of their
   own), reached by its address as a real cluster would be: its table must be identical to
   the local one, and its throughput (runs per second once the cluster is
   up) is compared with the local path's.  Steps 1 and 3 are repeated three
   times, alternately, and the best of each kept: the machine is shared, and
   its speed changes from one minute to the next.
"""
from __future__ import annotations

import argparse
import os
import pathlib
import shlex
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

STUDY = """
[base]
duration = 3.0
move_time = 3.0
[axes]
payload = {{from = 0, to = 1, num = {payloads}}}
model_error = {{from = -0.3, to = 0.3, num = {errors}}}
"""


def _start_cluster(tmp: pathlib.Path) -> dict:
    """``dask scheduler`` and ``dask worker --nworkers 2 --nthreads 1`` as subprocesses; their address."""
    import socket
    import subprocess

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    scheduler = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                                  "--port", str(port), "--no-dashboard"], **quiet)
    workers = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nworkers", "2",
                                "--nthreads", "1", "--no-dashboard", "--local-directory", str(tmp / "dask")],
                               **quiet)
    import distributed

    with distributed.Client(address, timeout=60) as client:
        client.wait_for_workers(2, timeout=60)
    return {"address": address, "processes": [workers, scheduler]}


def _load() -> str:
    try:
        return f"{os.getloadavg()[0]:.2f}"
    except OSError:
        return "?"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a 30 x 30 grid")
    args = ap.parse_args(argv)
    import pandas as pd

    from rrr_sym import sweep
    from rrr_sym.control import Gains
    from rrr_sym.simulate import ClosedLoop
    from rrr_sym.sweep.groups import cached_group

    side = 30 if args.quick else 100
    print(f"command: python {shlex.join(sys.argv)}")
    print(f"cores: {os.cpu_count()}, load average at the start: {_load()}")
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bench-sweep-"))
    path = tmp / "study.toml"
    path.write_text(STUDY.format(payloads=side, errors=side))
    warm = tmp / "warm.toml"
    warm.write_text("[base]\nduration = 3.0\nmove_time = 3.0\n[axes]\npayload = [0.0, 1.0]\nmodel_error = [-0.3]\n")
    sweep.run(sweep.read_study(warm, out=tmp / "warm"), workers=2)  # builds and compiles the loop once

    study = sweep.read_study(path, out=tmp / "local-0")
    runs = study.runs
    try:
        import distributed  # noqa: F401
    except ImportError:
        distributed = None
        print("Dask is not installed (pip install \"rrr_sym[cluster]\"): the cluster's figures are skipped")
    cluster = None
    if distributed is not None:
        # a cluster in processes of its own (a scheduler and two single-thread workers), reached by its address
        # as a real one would be: no Dask client lives in this process while the local path runs. Its first
        # study warms its workers up (imports, the loop), as a long study does in its first chunks.
        start = time.perf_counter()
        cluster = _start_cluster(tmp)
        startup = time.perf_counter() - start
        sweep.run(sweep.read_study(warm, out=tmp / "warm-dask"), scheduler=cluster["address"])
    repeats = 1 if args.quick else 3
    local, threads, dask = [], [], []
    uses_processes = sweep.wants_processes(study, 2)
    for k in range(repeats):  # alternately, so that a change in the machine's speed hits every path
        start = time.perf_counter()
        result = sweep.run(sweep.read_study(path, out=tmp / f"local-{k}"), workers=2, processes=uses_processes)
        local.append((time.perf_counter() - start, result))
        start = time.perf_counter()
        result = sweep.run(sweep.read_study(path, out=tmp / f"other-{k}"), workers=2, processes=not uses_processes)
        threads.append((time.perf_counter() - start, result))
        if cluster is not None:
            start = time.perf_counter()
            result = sweep.run(sweep.read_study(path, out=tmp / f"dask-{k}"), scheduler=cluster["address"])
            dask.append((time.perf_counter() - start, result))
    best_wall, best = min(local, key=lambda item: item[1].timing["chunks_wall_s"])
    t = best.timing
    thread_wall, thread_best = min(threads, key=lambda item: item[1].timing["chunks_wall_s"])
    how = ("2 worker processes" if uses_processes else "2 threads") + ", as the command runs a study of this size"
    other = "2 threads" if uses_processes else "2 worker processes"
    print(f"\n1. {runs} runs locally, {how} (best of {repeats}: "
          f"{', '.join(f'{w:.2f}' for w, _ in local)} s): {best_wall:.2f} s from the empty folder to the written "
          f"table, summary and figures ({t['chunks_wall_s']:.2f} s running the chunks: "
          f"{runs / t['chunks_wall_s']:.0f} runs/s); {t['chunks_computed']} chunks of {study.chunk_size} runs, "
          f"{t['seconds_per_chunk']:.3f} s per chunk on one worker ({t['seconds_per_run'] * 1e3:.3f} ms per run)")
    print(f"   target: <= 20 s: {'met' if best_wall <= 20 else 'NOT met'}")
    tt = thread_best.timing
    print(f"   on {other} instead (best of {repeats}: {', '.join(f'{w:.2f}' for w, _ in threads)} s): "
          f"{thread_wall:.2f} s, {tt['chunks_wall_s']:.2f} s running the chunks, {tt['seconds_per_run'] * 1e3:.3f} ms "
          f"per run on one worker")

    # 2. the references, on the same machine now
    task = next(iter(study.groups.values()))
    from rrr_sym.cli import simulate as sim

    model, plant, controller_model, trajectory, gains = sim.setup(task)
    bare = ClosedLoop(plant, controller_model, trajectory, "ctc", duration=3.0, fold="controller")
    count = min(runs, 2000)
    p = np.tile(model.params, (count, 1))
    p[:, model.param_names.index("payload")] = np.linspace(0.0, 1.0, count)
    bare.run_many(gains, p[:20], reduce=lambda r: r.max_error)
    start = time.perf_counter()
    bare.run_many(gains, p, reduce=lambda r: r.max_error, threads=2)
    per_many = (time.perf_counter() - start) / count
    group = cached_group(study, (), False)[0]
    G = Gains(group.gains["kp"], group.gains["kd"], group.gains["ki"])
    values = np.column_stack([np.linspace(0, 1, count), np.linspace(-0.3, 0.3, count)])

    def one(i):
        return group.loop.run(G, u_plant=values[i, :1], u_controller=values[i, 1:]).max_error

    with ThreadPoolExecutor(2) as pool:
        start = time.perf_counter()
        list(pool.map(one, range(count)))
        per_loop = (time.perf_counter() - start) / count
    per_study = best_wall / runs
    print(f"\n2. per run, wall time on 2 threads ({count} runs each, measured after the study):")
    print(f"   ClosedLoop.run_many (plant parameters as inputs, controller folded): {per_many * 1e3:.3f} ms")
    print(f"   the study's loop (ParameterMap inputs), called bare:               {per_loop * 1e3:.3f} ms")
    print(f"   the study, everything included:                                     {per_study * 1e3:.3f} ms "
          f"= {per_study / per_many:.2f} x run_many, {per_study / per_loop:.2f} x its bare loop")
    print(f"   target: within 20 % of run_many: {'met' if per_study <= 1.2 * per_many else 'NOT met'}")

    if cluster is None:
        return 0
    # 3. Dask
    best_dask_wall, best_dask = min(dask, key=lambda item: item[1].timing["chunks_wall_s"])
    td = best_dask.timing
    same = all(result.table.equals(local[0][1].table) for _, result in local + threads + dask)
    print(f"\n3. the same study on a Dask cluster of 2 worker processes, 1 thread each ({startup:.2f} s to start "
          f"it), by its address (best of {repeats}: {', '.join(f'{w:.2f}' for w, _ in dask)} s): "
          f"{best_dask_wall:.2f} s in all, {td['chunks_wall_s']:.2f} s running the chunks "
          f"({runs / td['chunks_wall_s']:.0f} runs/s); {td['seconds_per_chunk']:.3f} s per chunk of "
          f"{study.chunk_size} runs on one worker ({td['seconds_per_run'] * 1e3:.3f} ms per run)")
    print(f"   tables identical to the local runs' (every repeat, every path): {same}")
    ratio = t["chunks_wall_s"] / td["chunks_wall_s"]
    print(f"   throughput against the local path: {ratio:.2f} (target >= 0.80: {'met' if ratio >= 0.8 else 'NOT met'}); "
          f"against {other}: {tt['chunks_wall_s'] / td['chunks_wall_s']:.2f}")
    print(f"   sizing a cluster: {runs} runs of this task take {td['seconds_per_run'] * runs:.1f} worker-seconds; "
          f"W workers need about {td['seconds_per_run'] * runs:.0f} / W s plus the scheduling")
    for process in cluster["processes"]:
        process.terminate()
        process.wait(timeout=30)
    pd.testing.assert_frame_equal(best_dask.table, best.table)
    start = time.perf_counter()
    once = sweep.run(sweep.read_study(path, out=tmp / "once"), scheduler="local:2")
    wall = time.perf_counter() - start
    print(f"\n4. --scheduler local:2 (a LocalCluster started and closed by the study, its workers cold): {wall:.2f} s "
          f"in all, {once.timing['startup_s']:.2f} s of it starting the cluster; tables identical: "
          f"{once.table.equals(best.table)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
