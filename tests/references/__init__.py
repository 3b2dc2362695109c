"""Independent references for the tests, and the robots the tests write themselves.

Nothing here shares code with ``derive/`` or the runtime: robot files are read
with tomllib, the Pinocchio model is built from the DH tables as textbooks
state them, toppra times a path through its own interface, and
`references.latex_math` reads the printed equations back without the printer.
A test imports what it needs from here (``from references import ROBOTS,
pinocchio_model``); ``tests/`` is on ``sys.path`` through pytest's
``pythonpath`` setting.
"""
from .generated_functions import evaluate, load_casadi
from .pinocchio_reference import friction, pinocchio_model
from .robots import (COMPOUND_PENDULUM, GENERATED, LIGHT_PENDULUM, MODIFIED_RPR, PENDULUM, ROBOTS, ROOT, SEVENTHS,
                     SPINNER, angle, derive_robot, read_robot)
from .toppra_reference import toppra_timing

__all__ = ["COMPOUND_PENDULUM", "GENERATED", "LIGHT_PENDULUM", "MODIFIED_RPR", "PENDULUM", "ROBOTS", "ROOT", "SEVENTHS",
           "SPINNER", "angle", "derive_robot", "evaluate", "friction", "load_casadi", "pinocchio_model", "read_robot",
           "toppra_timing"]
