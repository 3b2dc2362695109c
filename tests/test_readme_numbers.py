"""The README's numbers are each checked, dated or not measurements, and the markers say what they check.

The convention is in ``readme_numbers``'s docstring and tests/README.md; the
comparison of every checked number with its command's output is
``test_readme.py::test_readme_number`` (slow: it runs the commands).
"""
from __future__ import annotations

import pathlib
import re

import pytest
import readme_numbers
from readme_numbers import CHECKS, DIGITS, Tolerance, read, unaccounted

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"


def test_every_number_of_the_readme_is_checked_dated_or_allowed():
    loose = [f"README.md line {n.line}: {n.text!r} in '...{n.context}...'" for n in unaccounted(README.read_text(
        encoding="utf-8"))]
    assert not loose, ("numbers that are neither followed by <!-- check: NAME --> (tests/readme_numbers.py: CHECKS), "
                       "in a paragraph 'measured on YYYY-MM-DD' with its `command`, nor in ALLOWED:\n"
                       + "\n".join(loose))


def test_every_marker_names_a_check_and_takes_its_numbers():
    markers = read(README.read_text(encoding="utf-8")).markers
    unknown = [f"line {m.line}: {m.name}" for m in markers if m.name not in CHECKS]
    assert not unknown, f"markers naming no check of readme_numbers.CHECKS: {unknown}"
    short = [f"line {m.line}: {m.name} takes {len(CHECKS[m.name].labels)} numbers, the paragraph has "
             f"{len(m.numbers)} before it" for m in markers if len(m.numbers) != len(CHECKS[m.name].labels)]
    assert not short, short
    unused = sorted(set(CHECKS) - {m.name for m in markers})
    assert not unused, f"checks no README marker names: {unused}"


SAMPLE = """Intro: CTC ends 0.35 rad off.

It ends 0.35<!-- check: final --> rad off (max errors 0.092°, 0.081°, 0.051°<!-- check: pair -->).

Fast: 4.5 ms (measured on 2026-12-14 with `python benchmarks/bench_simulate.py`).

| a | b |
| --- | --- |
| 1.36 µs | 22.4 s |

Not dated: 7.9 M/s (`python benchmarks/bench_dynamics.py`). Allowed: 0.5 kg.

```sh
$ python -m rrr_sym.simulate   # 12.5 in a block is the transcript's, not the scanner's
```
"""


def test_the_scanner_finds_the_unmarked_and_the_undated():
    monkey = dict(CHECKS, final=CHECKS["ctc_payload_final_error"], pair=CHECKS["study_within"])
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(readme_numbers, "CHECKS", monkey)
        found = unaccounted(SAMPLE)
        markers = read(SAMPLE).markers
    assert [(n.line, n.text) for n in found] == [(1, "0.35"), (3, "0.092"), (11, "7.9")]
    assert [(m.name, [n.text for n in m.numbers]) for m in markers] == [("final", ["0.35"]),
                                                                         ("pair", ["0.081", "0.051"])]


def test_a_marker_after_a_table_takes_the_table():
    text = "| x | y |\n| --- | --- |\n| 1.5 | 2.25 |\n\n<!-- check: study_within -->\n"
    assert [n.text for n in read(text).markers[0].numbers] == ["1.5", "2.25"]


@pytest.mark.parametrize("stated, actual, tolerance, agrees", [
    ("0.081", 0.08072, DIGITS, True), ("0.081", 0.0816, DIGITS, False),   # half a unit of the last digit
    ("4.0e-5", 8.93e-5, DIGITS, False), ("8.9e-5", 8.93e-5, DIGITS, True), ("3e-6", 3.49e-6, DIGITS, True),
    ("49", 43.4, Tolerance("rel", 0.1), False), ("44", 43.4, Tolerance("rel", 0.1), True),
    ("160", 537.8, DIGITS, False), ("538", 537.8, DIGITS, True), ("−30", -30.0, DIGITS, True),
    ("1e-4", 2.6e-5, Tolerance("below"), True), ("1e-4", 1.1e-4, Tolerance("below"), False),
    ("286", 286.0, Tolerance("exact"), True), ("286", 287.0, Tolerance("exact"), False),
])
def test_a_drifted_number_fails_its_tolerance(stated, actual, tolerance, agrees):
    assert tolerance.agrees(stated, actual) is agrees


@pytest.mark.parametrize("pattern, why", readme_numbers.ALLOWED)
def test_every_allowed_pattern_is_used(pattern, why):
    """An allow-list entry that matches nothing is stale: the README changed, and so should the list."""
    flat = re.sub(r"\s+", " ", readme_numbers.prose(README.read_text(encoding="utf-8")))
    assert re.search(pattern, flat), f"ALLOWED {pattern!r} ({why}) matches nothing in README.md"


@pytest.mark.parametrize("text, number", [
    ("It takes 22.4s a run.\n", "22.4"),                     # a unit written against the number
    ("The C is 538kB.\n", "538"),
    ("It is 25x faster.\n", "25"),
    ("It ends 8.9E-5 rad off.\n", "8.9E-5"),                 # an exponent in capitals
    ("- an item\n    - a nested item: 22.4 s\n", "22.4"),    # four spaces in a list: prose, not code
    ("1. a step\n\n    that takes 22.4 s\n", "22.4"),          # a list item's second paragraph
    ("A paragraph\n    continued: 22.4 s\n", "22.4"),         # a paragraph's lazy line, not a code block
    ("It runs 1 185 runs.\n", "185"),                        # a thousands separator leaves its last group
    ("It ends at −0.35 rad.\n", "−0.35"),
    ("| a | b |\n| --- | --- |\n| x | 22.4 s |\n", "22.4"),
])
def test_the_scanner_finds_a_number_however_it_is_written(text, number):
    assert [n.text for n in unaccounted(text)] == [number]


def test_an_indented_code_block_is_not_prose():
    assert unaccounted("A paragraph.\n\n    python -m rrr_sym.tune --duration 22.5\n\nThe end.\n") == []


def test_an_exponent_in_capitals_agrees_as_written():
    assert DIGITS.agrees("8.9E-5", 8.93e-5) and not DIGITS.agrees("8.9E-5", 8.0e-5)
