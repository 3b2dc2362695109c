"""How the derivation scales with the number of joints: derive time, code size, compile time, C speed.

    python benchmarks/bench_scale.py [--quick] [--baseline REV]
                                     [--before REV [--before-robots NAME ...]]

For every bundled robot (planar2r, rrr, scara, puma560, panda) this script prints

1. the wall time of ``python -m derive derive/robots/<name>.toml --out TMP --quiet``
   (a subprocess, imports included) and of ``make derive OUT=TMP`` for all robots;
   with ``--before REV``, also of the same derivation by the code of revision REV
   (extracted with ``git archive`` into a temporary folder) for ``--before-robots``;
2. the CasADi instruction count of every generated function, before and after,
   one table per robot: "after" from the fresh derivation's manifest
   (``functions[].ops.casadi_instructions`` and ``form``), "before" from the
   ``--before`` derivation, else from the manifest committed in ``--baseline``
   (``git show REV:generated/<name>/manifest.json``, for the robots that revision had);
3. the bytes of ``<name>.c`` and of ``casadi/*.casadi``, the time to compile the
   C with ``gcc -O2 -std=c99 -fPIC -shared`` (before and after), and the time of
   the first ``rrr_sym.load(name)`` with an empty cache (``RRR_SYM_CACHE`` set to a
   fresh temporary folder, in a subprocess);
4. per-call C timings of forward and inverse dynamics, parametric and folded,
   against Pinocchio's C++ ``aba`` / ``rnea``, from the harnesses of
   ``bench_dynamics.py`` (same states, same run, interleaved, minimum of repeats),
   and the issue's table of targets, each with PASS or NOT REACHED;
5. a summary of every target.

Puma 560 has friction in its generated dynamics and Pinocchio has none; its
timings compare anyway (its values are checked with the friction set to zero).
``--quick`` takes fewer timing repeats and ignores ``--before``.  The exit code is 1
when a derivation, a compilation, a load or a correctness check fails, else 0
(a target NOT REACHED does not change it).
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import shlex
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time
import traceback

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

import bench_derive  # noqa: E402
import bench_dynamics  # noqa: E402  (puts tests/ on sys.path for references)
from bench_dynamics import heading, table  # noqa: E402

import references  # noqa: E402  (tests/references/)

ROBOT_DIR = ROOT / "derive" / "robots"
#: the revision before the recursive derivation (issue 10)
BASELINE = "420c0e4"
COMPILE = ["-O2", "-std=c99", "-fPIC", "-shared"]

#: derive-time targets of the issue, seconds of wall time
DERIVE_TARGETS = {"puma560": 30.0}
DERIVE_TARGET_7 = 60.0  # any 7-joint robot
MAKE_DERIVE_TARGET = 180.0
#: targets for a 7-joint robot
C_BYTES_7, CASADI_BYTES_7, COMPILE_S_7, FIRST_LOAD_S_7 = 250_000, 1_000_000, 15.0, 15.0

TARGETS: list[list[str]] = []  # figure, measured, target, status
FAILURES: list[str] = []


def status(ok):
    return "PASS" if ok else "NOT REACHED"


def target(figure, measured, goal, ok):
    TARGETS.append([figure, measured, goal, status(ok)])


def fail(message):
    FAILURES.append(message)
    print(f"FAILED: {message}")


def robots_by_size():
    """The bundled robots, fewest joints first: (name, number of joints)."""
    sizes = {p.stem: len(references.read_robot(p)["links"]) for p in ROBOT_DIR.glob("*.toml")}
    return sorted(sizes.items(), key=lambda item: (item[1], item[0]))


def git(*args, **kwargs):
    return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, check=True, **kwargs).stdout


def extract(rev, paths, dest):
    """The files of revision ``rev`` under ``paths`` written into ``dest`` (``git archive``; nothing else is touched)."""
    dest.mkdir(parents=True, exist_ok=True)
    archive = dest / ".archive.tar"
    archive.write_bytes(git("archive", "--format=tar", rev, *paths))
    with tarfile.open(archive) as tar:
        tar.extractall(dest, filter="data")
    archive.unlink()
    return dest


def committed_robots(rev):
    """The robots with a committed generated/<name>/ folder in ``rev``."""
    out = git("ls-tree", "--name-only", f"{rev}:generated", text=True)
    return set(out.split())


def manifest_functions(folder):
    manifest = json.loads((folder / "manifest.json").read_text())
    return {f["name"]: f for f in manifest["functions"]}


def kb(nbytes):
    return "-" if nbytes is None else f"{nbytes / 1000:.1f} kB"


def seconds(x):
    return "-" if x is None else f"{x:.1f} s"


# ----------------------------------------------------------------------------
# 1. derive time
# ----------------------------------------------------------------------------

def derive_all(out):
    """Wall time of the ``make derive`` recipe for every robot, into ``out`` (not generated/)."""
    cmd = ["make", "-s", "derive", f"PYTHON={sys.executable}", f"OUT={out}"]
    print(f"$ {shlex.join(cmd)}", flush=True)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        fail(f"make derive exited with {proc.returncode}: {(proc.stderr or proc.stdout).strip()[-2000:]}")
        return None
    return wall


def derive_times(robots, tmp, before, before_robots):
    heading("1. Derive time (wall time of a `python -m derive` subprocess, imports and all emitters included)")
    after, old = {}, {}
    for name, _n in robots:
        res = bench_derive.time_derive(name, tmp / "after")
        if res["rc"] != 0:
            fail(f"python -m derive {name} exited with {res['rc']}")
        after[name] = res
    if before is not None:
        src = extract(before, ["derive", "src", "pyproject.toml"], tmp / "before-src")
        print(f"revision {before} ({git('rev-parse', '--short', before, text=True).strip()}) extracted into {src}")
        have = {p.stem for p in (src / "derive" / "robots").glob("*.toml")}
        for name in before_robots:
            robot_file = (src if name in have else ROOT) / "derive" / "robots" / f"{name}.toml"
            if name not in have:
                print(f"({name}: revision {before} has no robot file; its code derives today's {robot_file})")
            res = bench_derive.time_derive(name, tmp / "before", root=src, robot_file=robot_file)
            if res["rc"] != 0:
                print(f"  {name}: the derivation of revision {before} exited with {res['rc']}")
            old[name] = res
    print()
    all_s = derive_all(tmp / "all")
    rows = []
    for name, n in robots:
        a = after[name]["wall_s"] if after[name]["rc"] == 0 else None
        b = old[name]["wall_s"] if name in old and old[name]["rc"] == 0 else None
        goal = DERIVE_TARGET_7 if n == 7 else DERIVE_TARGETS.get(name)
        verdict = "-" if goal is None or a is None else status(a <= goal)
        rows.append([name, n, seconds(b), seconds(a), "-" if a is None or b is None else f"{b / a:.1f}x",
                     "-" if goal is None else f"<= {goal:g} s", verdict])
        if goal is not None and a is not None:
            target(f"derive {name} ({n} joints)", seconds(a), f"<= {goal:g} s", a <= goal)
    rows.append(["all (make derive)", "", "-", seconds(all_s), "-", f"<= {MAKE_DERIVE_TARGET:g} s",
                 "-" if all_s is None else status(all_s <= MAKE_DERIVE_TARGET)])
    if all_s is not None:
        target("make derive, all bundled robots", seconds(all_s), f"<= {MAKE_DERIVE_TARGET:g} s",
               all_s <= MAKE_DERIVE_TARGET)
    print()
    table(["robot", "joints", f"before ({before})" if before else "before", "after", "before/after", "target",
           "status"], rows)
    if before is None:
        print("(before: not derived; give --before REV to time the derivation of revision REV)")
    return after, old


# ----------------------------------------------------------------------------
# 2. CasADi instruction counts
# ----------------------------------------------------------------------------

def before_folders(robots, tmp, old, before, baseline):
    """Robot -> (folder holding its 'before' generated files, where they come from)."""
    folders = {}
    derived = {name for name, res in old.items() if res["rc"] == 0}
    for name in derived:
        folders[name] = (tmp / "before" / name, f"derived now by revision {before}")
    rev = before or baseline
    committed = committed_robots(rev)
    for name, _n in robots:
        if name not in folders and name in committed:
            extract(rev, [f"generated/{name}"], tmp / "committed")
            folders[name] = (tmp / "committed" / "generated" / name, f"committed in revision {rev}")
    return folders


def instruction_counts(robots, tmp, before_of):
    heading("2. CasADi instructions per function (manifest ops.casadi_instructions), before and after")
    for name, n in robots:
        after = manifest_functions(tmp / "after" / name)
        folder, source = before_of.get(name, (None, None))
        old = manifest_functions(folder) if folder is not None else {}
        print(f"\n{name} ({n} joints); after: derived now by this checkout; before: "
              f"{source or 'none (the revision has no such robot)'}")
        rows, total_a, total_b = [], 0, 0
        for fname, f in after.items():
            a = f["ops"]["casadi_instructions"]
            b = old.get(fname, {}).get("ops", {}).get("casadi_instructions")
            total_a += a
            total_b += b or 0
            rows.append([fname, "-" if b is None else b, a, "-" if b is None else f"{b / a:.2f}", f.get("form", "-")])
        rows.append(["(all functions)", total_b if old else "-", total_a,
                     f"{total_b / total_a:.2f}" if old else "-", ""])
        table(["function", "before", "after", "before/after", "form"], rows)


# ----------------------------------------------------------------------------
# 3. size, compile time, first load
# ----------------------------------------------------------------------------

def sizes(folder, name):
    """(bytes of <name>.c, bytes of casadi/*.casadi) of a model folder."""
    c = folder / f"{name}.c"
    casadi_bytes = sum(p.stat().st_size for p in (folder / "casadi").glob("*.casadi"))
    return (c.stat().st_size if c.exists() else None), casadi_bytes


def compile_time(folder, name, out):
    """Seconds of ``gcc -O2 -std=c99 -fPIC -shared <name>.c``, or None when it fails."""
    cmd = ["gcc", *COMPILE, f"-I{folder}", str(folder / f"{name}.c"), "-o", str(out), "-lm"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        fail(f"{shlex.join(cmd)} exited with {proc.returncode}: {proc.stderr.strip()[-1000:]}")
        return None
    return wall


FIRST_LOAD = """
import json, sys, time
t0 = time.perf_counter()
import rrr_sym
t1 = time.perf_counter()
rrr_sym.load(sys.argv[1])
t2 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "load_s": t2 - t1}))
"""


def first_load(name, cache):
    """(seconds of the first ``rrr_sym.load(name)`` with an empty cache, seconds of ``import rrr_sym``, stderr)."""
    env = dict(os.environ, RRR_SYM_CACHE=str(cache), PYTHONPATH=str(ROOT / "src"))
    proc = subprocess.run([sys.executable, "-c", FIRST_LOAD, name], cwd=ROOT, env=env, capture_output=True,
                          text=True)
    if proc.returncode != 0:
        fail(f"first rrr_sym.load({name!r}) exited with {proc.returncode}: {proc.stderr.strip()[-1000:]}")
        return None, None, proc.stderr
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    return res["load_s"], res["import_s"], proc.stderr


def size_and_compile(robots, tmp, before_of, compile_before):
    heading("3. Size, compile time (gcc " + " ".join(COMPILE) + "), first rrr_sym.load with an empty cache")
    print("gcc:", bench_dynamics.compiler_version("gcc"))
    print("first load: `rrr_sym.load(name)` (bundled model, backend auto) in a fresh subprocess with "
          "RRR_SYM_CACHE set to an empty temporary folder; import rrr_sym not included")
    rows = []
    for name, n in robots:
        c_a, cas_a = sizes(tmp / "after" / name, name)
        t_a = compile_time(tmp / "after" / name, name, tmp / f"{name}-after.so")
        folder = before_of.get(name, (None, None))[0]
        c_b, cas_b = sizes(folder, name) if folder is not None else (None, None)
        t_b = compile_time(folder, name, tmp / f"{name}-before.so") if folder is not None and compile_before else None
        cache = tmp / f"cache-{name}"
        cache.mkdir()
        load_s, import_s, err = first_load(name, cache)
        for line in err.strip().splitlines():
            print(f"  {name} load stderr: {line}")
        rows.append([name, n, kb(c_b), kb(c_a), kb(cas_b), kb(cas_a), seconds(t_b), seconds(t_a), seconds(load_s)])
        if n == 7:
            if c_a is not None:
                target(f"C source {name} ({n} joints)", kb(c_a), f"<= {C_BYTES_7 / 1000:g} kB", c_a <= C_BYTES_7)
            target(f"CasADi files {name}, all", kb(cas_a), f"<= {CASADI_BYTES_7 / 1e6:g} MB", cas_a <= CASADI_BYTES_7)
            if t_a is not None:
                target(f"gcc -O2 compile {name}", seconds(t_a), f"<= {COMPILE_S_7:g} s", t_a <= COMPILE_S_7)
            if load_s is not None:
                target(f"first rrr_sym.load({name!r}), empty cache", seconds(load_s), f"<= {FIRST_LOAD_S_7:g} s",
                       load_s <= FIRST_LOAD_S_7)
    table(["robot", "joints", "C before", "C after", "CasADi before", "CasADi after", "gcc -O2 before",
           "gcc -O2 after", "first load after"], rows)
    print("(before: the same folders as in section 2; kB = 1000 bytes; CasADi = all casadi/*.casadi files; "
          + ("compile before: timed" if compile_before else "compile before: not timed in --quick mode") + ")")


# ----------------------------------------------------------------------------
# 4. C timings vs Pinocchio
# ----------------------------------------------------------------------------

def c_timings(robots, quick):
    heading("4. C per call against Pinocchio C++ (benchmarks/bench_dynamics.py's harnesses)")
    if quick:
        rounds, repeats, target_ms = 1, 3, 20.0
    else:
        rounds, repeats, target_ms = 3, 5, 50.0
    print("Correctness first (as bench_dynamics.py checks it):")
    loaded = [bench_dynamics.Robot(name) for name, _n in robots]
    for r in loaded:
        bench_dynamics.correctness(r)
    if bench_dynamics.FAILURES:
        for message in bench_dynamics.FAILURES:
            fail(message)
        print("correctness checks failed: no C timings")
        return
    pin_models = [(r.name, r.pmodel) for r in loaded]
    pin_models += [(name, references.pinocchio_model(references.read_robot(name))[0])
                   for name in bench_dynamics.PIN_ROBOTS if name not in {r.name for r in loaded}]
    res = bench_dynamics.in_c(loaded, sorted(pin_models), rounds, repeats, target_ms)
    for message in bench_dynamics.FAILURES:
        fail(message)
    n_of = dict(robots)

    def figure(robot, func, label):
        cell = res.get(robot, {}).get(func)
        if cell is None:
            return None, None
        pin = cell["pinocchio"]
        return cell[label], (None if pin is None else pin / cell[label])

    heading("The issue's table (C, ns per call, ratio = Pinocchio / ours, same run)")
    rows = []

    def ratio_row(text, robot, func, label, ref, goal):
        ns, ratio = figure(robot, func, label)
        if ns is None or ratio is None:
            rows.append([text, "-", f">= {goal:g}x faster", "n/a"])
            return
        measured = f"{ratio:.2f}x ({ns:.1f} ns vs {ns * ratio:.1f} ns {ref})"
        rows.append([text, measured, f">= {goal:g}x faster", status(ratio >= goal)])
        target(text, measured, f">= {goal:g}x", ratio >= goal)

    for name in (name for name, n in robots if n == 7):
        ratio_row(f"C forward dynamics, 7-joint ({name}), parametric, vs Pinocchio C++ ABA", name,
                  "forward_dynamics", "parametric", "aba", 2)
    ratio_row("C forward dynamics, Puma, parametric, vs ABA", "puma560", "forward_dynamics", "parametric", "aba", 5)
    ratio_row("C forward dynamics, Puma, folded, vs ABA", "puma560", "forward_dynamics", "folded", "aba", 8)
    ratio_row("C inverse dynamics, seed arm (rrr), folded, vs RNEA", "rrr", "inverse_dynamics", "folded", "rnea", 10)
    ns, _ = figure("rrr", "forward_dynamics", "folded")
    if ns is not None:
        rows.append(["C forward dynamics, seed arm (rrr), folded", f"{ns:.1f} ns", "<= 35 ns", status(ns <= 35)])
        target("C forward dynamics, seed arm (rrr), folded", f"{ns:.1f} ns", "<= 35 ns", ns <= 35)
    table(["figure", "measured", "to reach", "status"], rows)
    print("(Puma 560's libraries include its friction; Pinocchio has none.)")
    rows = []
    for name, cells in res.items():
        for func, cell in cells.items():
            pin = cell["pinocchio"]
            rows.append([name, n_of.get(name, "?"), func, f"{cell['parametric']:.1f}", f"{cell['folded']:.1f}",
                         "-" if pin is None else f"{pin:.1f}",
                         "-" if pin is None else f"{pin / cell['parametric']:.2f}x",
                         "-" if pin is None else f"{pin / cell['folded']:.2f}x"])
    print()
    table(["robot", "joints", "function", "parametric ns", "folded ns", "Pinocchio ns (aba / rnea)",
           "pin/parametric", "pin/folded"], rows)


# ----------------------------------------------------------------------------

def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="fewer timing repeats, no compile of the before C, --before ignored")
    parser.add_argument("--before", metavar="REV",
                        help="also derive with the code of revision REV (e.g. 420c0e4; slow for 7 joints)")
    parser.add_argument("--before-robots", nargs="+", metavar="NAME",
                        help="robots to derive with --before REV (default: all bundled robots)")
    parser.add_argument("--baseline", metavar="REV", default=BASELINE,
                        help=f"without --before, the revision whose committed generated/ gives the before columns "
                             f"(default: {BASELINE})")
    args = parser.parse_args(argv)

    robots = robots_by_size()
    names = [name for name, _n in robots]
    unknown = [name for name in args.before_robots or [] if name not in names]
    if unknown:
        parser.error(f"--before-robots: no bundled robot {', '.join(unknown)} (bundled: {', '.join(names)})")
    before = None if args.quick else args.before
    if args.quick and args.before:
        print("(--quick: --before ignored)")
    if before is not None:
        try:
            git("rev-parse", "--verify", f"{before}^{{commit}}")
        except subprocess.CalledProcessError:
            parser.error(f"--before: {before!r} is not a revision of {ROOT}")
    try:
        git("rev-parse", "--verify", f"{args.baseline}^{{commit}}")
    except subprocess.CalledProcessError:
        parser.error(f"--baseline: {args.baseline!r} is not a revision of {ROOT}")

    bench_dynamics.print_machine()
    print("mode:", "quick" if args.quick else "full", "| robots:", ", ".join(f"{a} ({n})" for a, n in robots))
    print("load average (1, 5, 15 min) at start: " + ", ".join(f"{x:.2f}" for x in os.getloadavg()))

    tmp = pathlib.Path(tempfile.mkdtemp(prefix="rrr_sym_bench_scale_"))
    try:
        sections = []
        _after, old = derive_times(robots, tmp, before, args.before_robots or names)
        if any(not (tmp / "after" / name / "manifest.json").exists() for name in names):
            print("\nA derivation failed: sections 2 and 3 are skipped.")
        else:
            before_of = before_folders(robots, tmp, old, before, args.baseline)
            sections += [("instruction counts", lambda: instruction_counts(robots, tmp, before_of)),
                         ("size and compile", lambda: size_and_compile(robots, tmp, before_of, not args.quick))]
        sections.append(("C timings", lambda: c_timings(robots, args.quick)))
        for label, run in sections:
            try:
                run()
            except Exception:  # report and go on with the other sections; the exit code says it
                traceback.print_exc(file=sys.stdout)
                fail(f"section {label!r} crashed")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    heading("5. Targets of the issue")
    print("load average (1, 5, 15 min) at the end: " + ", ".join(f"{x:.2f}" for x in os.getloadavg()))
    table(["figure", "measured", "target", "status"], TARGETS)
    print()
    if FAILURES:
        print(f"{len(FAILURES)} failure(s):")
        for message in FAILURES:
            print("  -", message)
        return 1
    print("Every derivation, compilation, load and correctness check succeeded.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
