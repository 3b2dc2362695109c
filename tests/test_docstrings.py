"""Every public function and class of the trajectory, IK, control, identification and path-timing modules documents each of its
parameters.

In the manner of python-control's ``control/tests/docstrings_test.py``: the
signature is the truth, the numpydoc ``Parameters`` section must name every
argument (``*args``/``**kwargs`` by their starred names) and nothing else.
"""
from __future__ import annotations

import inspect

import pytest
from docstring_check import documented, expected, public_callables, sections

import rrr_sym.control
import rrr_sym.excitation
import rrr_sym.identify
import rrr_sym.recording
import rrr_sym.trajectory
import rrr_sym.trajectory.ik
import rrr_sym.plan
import rrr_sym.plan.io
import rrr_sym.plan.limits
import rrr_sym.plan.path_timing
import rrr_sym.plan.paths
import rrr_sym.plan.result
import rrr_sym.plan.solve
import rrr_sym.plan.transcription
import rrr_sym.model.units
import rrr_sym.model.variants

MODULES = (rrr_sym.trajectory, rrr_sym.trajectory.ik, rrr_sym.control, rrr_sym.model.units,
           rrr_sym.model.variants, rrr_sym.excitation, rrr_sym.recording, rrr_sym.identify, rrr_sym.plan,
           rrr_sym.plan.io, rrr_sym.plan.limits, rrr_sym.plan.path_timing, rrr_sym.plan.paths, rrr_sym.plan.result,
           rrr_sym.plan.solve, rrr_sym.plan.transcription)
CALLABLES = public_callables(MODULES)


def test_the_walk_finds_the_api():
    labels = {label for label, _, _ in CALLABLES}
    for label in ("rrr_sym.trajectory.Quintic", "rrr_sym.trajectory.Quintic.evaluate", "rrr_sym.trajectory.task_space_move",
                  "rrr_sym.trajectory.ik.numeric_ik", "rrr_sym.trajectory.ik.IKSolution.q_or_raise", "rrr_sym.control.Gains.for_joints",
                  "rrr_sym.control.control_law"):
        assert label in labels
    # the parser reads what the project writes
    doc = "Summary.\n\nParameters\n----------\nq0, qf : array_like\n    Poses.\n**limits\n    Limits.\n\nReturns\n-------\nx : int\n"
    assert documented(sections(doc)["Parameters"]) == {"q0", "qf", "**limits"}


@pytest.mark.parametrize("label, obj, titles", CALLABLES, ids=[c[0] for c in CALLABLES])
def test_every_parameter_is_documented(label, obj, titles):
    try:
        signature = inspect.signature(obj)
    except ValueError:  # a class built by a built-in (a Warning subclass): it takes the message, nothing to document
        assert inspect.isclass(obj) and issubclass(obj, BaseException), label
        return
    want = expected(signature)
    if not want:
        return
    parts = sections(obj.__doc__)
    have = set().union(*(documented(parts.get(t, "")) for t in titles))
    missing = sorted(want - have)
    assert not missing, f"{label}: parameters not documented: {', '.join(missing)}"
    if "Parameters" in parts:  # and nothing documented that the signature does not take
        extra = sorted(documented(parts["Parameters"]) - want)
        assert not extra, f"{label}: documents parameters it does not take: {', '.join(extra)}"


@pytest.mark.parametrize("module", MODULES, ids=lambda m: m.__name__)
def test_module_examples_run(module):
    import doctest

    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0
