"""The model side: loading a generated robot model and evaluating its dynamics from NumPy.

Submodules: `model` (`Model`, `load`), `generated` (finding, reading and
checking the folders ``python -m derive`` writes), `native` (compiling C
once, cached by content; `CompileError`), `folded` (the CasADi functions
with a model's parameter values folded in, for `Model.specialize`), `rules`
(the robot file's rules on parameter values), `variants` (plant variants:
`added_payload`, `scaled_inertia`), `equations` (`Equations`, the documents derive writes)
and `units` (`units.JointUnits`, the units of joint quantities by joint type).
"""
from __future__ import annotations

from .equations import Equations
from .generated import ModelFolderError, bundled_robots
from .model import BACKENDS, BaseParameters, Model, SingularMassMatrix, load
from .native import CompileError
from .rules import check_physical, physical_rows
from .variants import added_payload, scaled_inertia

__all__ = ["Model", "load", "BACKENDS", "SingularMassMatrix", "BaseParameters", "Equations", "CompileError",
           "ModelFolderError", "bundled_robots", "check_physical", "physical_rows", "added_payload",
           "scaled_inertia"]
