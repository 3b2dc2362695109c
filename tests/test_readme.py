"""The README runs as written: every ``sh`` and ``python`` block, in order, in one scratch folder.

A ``sh`` block is a list of commands, each of which must succeed, or a
transcript: ``$ command`` followed by the lines it prints (each of which must
appear in its output; a transcript that prints ``error: ...`` must exit
non-zero).  A ``python`` block runs in one namespace shared by every Python
block, as a reader pasting them into one session would.  A ``toml`` block whose info string says ``file=NAME`` is written to
the scratch folder as ``NAME`` (a study or task file the next commands read).  Blocks whose info
string says ``notest`` (installing the package, running this test suite,
regenerating every model) are not run here: CI runs the first two, and the
freshness test derives every model.

The scratch folder links the checkout's ``derive`` and ``generated``
folders, so the README's relative paths work; what the commands write stays
in the scratch folder.

Then every number the README marks ``<!-- check: NAME -->`` is compared with
what its command gives (``readme_numbers.CHECKS``: the command, the value
read from its output in the scratch folder, the tolerance), reusing what the
blocks wrote; ``test_readme_numbers.py`` holds the quick checks of the
markers themselves and of the numbers no marker follows.
"""
from __future__ import annotations

import os
import pathlib
import re
import subprocess
import sys

import pytest
import readme_numbers

#: Whole processes and cluster runs: left out of the quick tier (`-m "not slow"`).
pytestmark = pytest.mark.slow

ROOT = pathlib.Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
FENCE = re.compile(r"^```(?P<lang>[\w-]*)(?P<info>[^\n]*)\n(?P<body>.*?)^```\s*$", re.MULTILINE | re.DOTALL)
#: Seconds one command may take (a tuning run compiles its NLP on first use).
TIMEOUT = 600


def blocks():
    """``(line, lang, body)`` of every block the test runs, in the README's order."""
    text = README.read_text(encoding="utf-8")
    found = []
    for m in FENCE.finditer(text):
        runs = m["lang"] in ("sh", "python") or (m["lang"] == "toml" and "file=" in m["info"])
        if runs and "notest" not in m["info"]:
            found.append((text.count("\n", 0, m.start()) + 1, m["lang"] + m["info"].strip().replace(" ", ""),
                          m["body"]))
    return found


def _strip_comment(line: str) -> str:
    """A shell line without its trailing ``# comment`` (a # preceded by whitespace, outside quotes)."""
    quote = None
    for k, ch in enumerate(line):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (k == 0 or line[k - 1].isspace()):
            return line[:k].rstrip()
    return line.rstrip()


def commands(body: str):
    """``(command, expected_lines)`` of a sh block; expected_lines is None for a plain command."""
    lines, out, k = body.splitlines(), [], 0
    while k < len(lines):
        line = lines[k]
        k += 1
        while line.endswith("\\") and k < len(lines):
            line = line[:-1] + " " + lines[k].strip()
            k += 1
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        if line.startswith("$ "):
            expected = []
            while k < len(lines) and lines[k].strip() and not lines[k].startswith("$ "):
                expected.append(lines[k].strip())
                k += 1
            out.append((_strip_comment(line[2:]), expected))
        else:
            out.append((_strip_comment(line), None))
    return out


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    folder = tmp_path_factory.mktemp("readme")
    for name in ("derive", "generated"):
        (folder / name).symlink_to(ROOT / name, target_is_directory=True)
    env = dict(os.environ)
    env["PATH"] = os.path.dirname(sys.executable) + os.pathsep + env.get("PATH", "")
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env["MPLBACKEND"] = "Agg"
    return {"folder": folder, "env": env, "namespace": {"__name__": "__readme__"}}


def test_readme_has_runnable_blocks():
    kinds = [lang for _, lang, _ in blocks()]
    assert kinds.count("sh") >= 3 and kinds.count("python") >= 1, kinds


@pytest.mark.parametrize("line, lang, body", blocks(), ids=[f"line{b[0]}-{b[1]}" for b in blocks()])
def test_readme_block_runs(workspace, monkeypatch, line, lang, body):
    folder = workspace["folder"]
    if lang.startswith("toml"):
        (folder / lang.split("file=", 1)[1]).write_text(body)
        return
    if lang == "python":
        import matplotlib

        matplotlib.use("Agg")
        monkeypatch.chdir(folder)
        code = compile(body, f"README.md, the block at line {line}", "exec")
        exec(code, workspace["namespace"])  # noqa: S102 - the README's own example code
        return
    for command, expected in commands(body):
        done = subprocess.run(["bash", "-c", command], cwd=folder, env=workspace["env"], capture_output=True,
                              text=True, timeout=TIMEOUT)
        output = done.stdout + done.stderr
        where = f"README.md line {line}: {command!r} (exit {done.returncode})\n{output[-3000:]}"
        if expected is None:
            assert done.returncode == 0, where
            continue
        printed = [s.strip() for s in output.splitlines()]
        for want in expected:
            assert want in printed, f"{where}\nexpected the line {want!r}"
        if any(want.startswith("error:") for want in expected):
            assert done.returncode != 0, where


def _checked():
    """``{name: [marker, ...]}`` of the README's check markers, in the README's order."""
    found = {}
    for marker in readme_numbers.read(README.read_text(encoding="utf-8")).markers:
        found.setdefault(marker.name, []).append(marker)
    return found


@pytest.mark.parametrize("name", list(_checked()))
def test_readme_number(workspace, name):
    """The README's numbers marked ``<!-- check: name -->`` are what the command gives, within the check's
    tolerance (after the blocks: their outputs are reused; a command whose output is missing runs here)."""
    check, folder = readme_numbers.CHECKS[name], workspace["folder"]
    if not (folder / check.output).exists():
        for command in check.commands:
            done = subprocess.run(["bash", "-c", command], cwd=folder, env=workspace["env"], capture_output=True,
                                  text=True, timeout=TIMEOUT)
            assert done.returncode == 0, f"{command!r} (exit {done.returncode})\n{(done.stdout + done.stderr)[-3000:]}"
    actual = check.read(folder)
    assert len(actual) == len(check.labels), (name, actual)
    wrong = [f"README.md line {marker.line}: {label} is {number.text} there, {value:.6g} now ({check.tolerance})"
             for marker in _checked()[name] for label, number, value in zip(check.labels, marker.numbers, actual)
             if not check.tolerance.agrees(number.text, value)]
    assert not wrong, "\n".join(wrong)
