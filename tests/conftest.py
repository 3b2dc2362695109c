"""Session fixtures the test modules share: the bundled robots, loaded once.

A loaded `rrr_sym.Model` is not changed by its methods (``with_params`` and
``specialize`` return new models), so one instance per robot can serve every
test; loading compiles the C once per session instead of once per module.
"""
from __future__ import annotations

import pytest

import rrr_sym


@pytest.fixture(scope="session")
def rrr():
    """The seed RRR articulated arm (3 revolute joints)."""
    return rrr_sym.load("rrr")


@pytest.fixture(scope="session")
def planar2r():
    """The planar two-link arm."""
    return rrr_sym.load("planar2r")


@pytest.fixture(scope="session")
def puma560():
    """The Puma 560 (6 revolute joints)."""
    return rrr_sym.load("puma560")
