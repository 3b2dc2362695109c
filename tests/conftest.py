"""Session fixtures the test modules share: the bundled robots, loaded once.

A loaded `rrr_sym.Model` is not changed by its methods (``with_params`` and
``specialize`` return new models), so one instance per robot can serve every
test; loading compiles the C once per session instead of once per module.

Tests marked ``slow`` (derivations and documents of the large arms, whole
command-line processes with signals, cluster runs, long optimisations) are
left out of the quick tier, ``python -m pytest -m "not slow"``; the full
suite runs them all.
"""
from __future__ import annotations

import pathlib

import pytest

import rrr_sym

#: Robots whose derivation, documents or first compile take tens of seconds: every test parametrised over one is slow.
LARGE_ARMS = ("panda", "puma560")


#: The files that take minutes, run first: pytest-xdist hands out whole files in the order collected, and one of
#: these collected last would keep one worker busy long after the other has finished.
LONGEST_FIRST = ("test_readme.py", "derive/test_generated.py", "derive/documents/test_read_back.py",
                 "derive/documents/test_numeric.py", "cli/test_simulate.py", "derive/documents/test_trig.py")


def pytest_collection_modifyitems(config, items):
    """Mark ``slow`` every test parametrised over a large arm (its id names the arm); put `LONGEST_FIRST` first."""
    for item in items:
        callspec = getattr(item, "callspec", None)
        if callspec is not None and any(arm in str(value) for arm in LARGE_ARMS
                                        for value in (*callspec.params.values(), callspec.id)):
            item.add_marker(pytest.mark.slow)
    here = pathlib.Path(__file__).resolve().parent
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(pathlib.Path(item.fspath).relative_to(here).as_posix(), len(rank)))


@pytest.fixture(scope="session")
def rrr():
    """The seed RRR articulated arm (3 revolute joints)."""
    return rrr_sym.load("rrr")


@pytest.fixture(scope="session")
def planar2r():
    """The planar two-link arm."""
    return rrr_sym.load("planar2r")


@pytest.fixture(scope="session")
def scara():
    """The SCARA (4 joints, the third prismatic)."""
    return rrr_sym.load("scara")


@pytest.fixture(scope="session")
def puma560():
    """The Puma 560 (6 revolute joints)."""
    return rrr_sym.load("puma560")
