"""`Model.equations`: the generated documents, read by the runtime (which never imports SymPy)."""
from __future__ import annotations

import re
import shutil
import subprocess
import sys

import pytest

import rrr_sym
from rrr_sym.model.generated import find_model


@pytest.fixture(scope="module")
def rrr():
    return rrr_sym.load("rrr", backend="casadi")


@pytest.mark.parametrize("numeric,stem", [(False, "equations"), (True, "equations_numeric")])
def test_reads_the_generated_files(rrr, numeric, stem):
    eq = rrr.equations(numeric=numeric)
    folder = find_model("rrr")
    assert eq.markdown == (folder / f"{stem}.md").read_text(encoding="utf-8")
    assert eq.latex == (folder / f"{stem}.tex").read_text(encoding="utf-8")
    assert eq.numeric is numeric and eq.markdown_path == folder / f"{stem}.md"
    assert eq._repr_markdown_() == eq.markdown == str(eq)
    assert stem in repr(eq)


def test_latex_repr_is_the_display_math_alone(rrr):
    eq = rrr.equations()
    latex = eq._repr_latex_()
    assert latex.startswith("$$") and latex.endswith("$$")
    assert latex.count("$$") == 2 * eq.markdown.count("\\begin{aligned}")
    assert "<!--" not in latex and "| `" not in latex and "##" not in latex  # no comment, table or heading
    assert "M_{11} &= " in latex


def test_numeric_document_has_numbers_where_the_symbolic_has_symbols(rrr):
    sym, num = rrr.equations(), rrr.equations(numeric=True)
    # the dynamics, before the section on the regressor, which lists the dynamic parameters as symbols
    dynamics = re.split(r"^## \d+\. Regressor and base parameters$", num.markdown, flags=re.M)
    assert len(dynamics) == 2 and r"\bar{m}_{2}" in dynamics[1]
    assert r"\bar{m}_{2}" in sym.markdown and r"\bar{m}_{2}" not in dynamics[0]
    assert "G_{1} &= 0" in num.markdown  # gravity along -z: the base joint carries no gravity torque


def test_numeric_refuses_a_model_with_other_parameters(rrr):
    changed = rrr.with_params(payload=0.5, m2=1.4)
    with pytest.raises(ValueError, match=r"m2, payload differ"):
        changed.equations(numeric=True)
    assert changed.equations().markdown == rrr.equations().markdown  # symbols: true for any parameters


@pytest.mark.parametrize("bad", ["yes", 1, None])
def test_numeric_must_be_a_bool(rrr, bad):
    with pytest.raises(TypeError, match="numeric must be True or False"):
        rrr.equations(numeric=bad)


def test_a_numpy_bool_is_a_bool(rrr):
    import numpy as np

    assert rrr.equations(numeric=np.True_).numeric is True
    with pytest.raises(ValueError, match=r"m2 differs from them"):
        rrr.with_params(m2=1.4).equations(numeric=np.True_)


def test_a_folder_without_the_documents_says_how_to_make_them(tmp_path):
    folder = tmp_path / "rrr"
    shutil.copytree(find_model("rrr"), folder)
    model = rrr_sym.load(str(folder), backend="casadi")  # (loading checks every file the manifest lists)
    (folder / "equations_numeric.md").unlink()
    assert model.equations().markdown  # the other document is still there
    with pytest.raises(FileNotFoundError, match=r"equations_numeric\.md does not exist; derive the model again"):
        model.equations(numeric=True)


def test_reading_the_equations_does_not_import_sympy():
    code = "import sys, rrr_sym; rrr_sym.load('rrr', backend='casadi').equations(numeric=True); print('sympy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
