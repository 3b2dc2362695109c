"""Compiling CasADi functions to C, with a plain C API, cached like the generated models.

`compile_functions` generates C for a set of CasADi functions with
``casadi.CodeGenerator`` and appends, for each function exported as ``name``,
the wrappers

    void <name>(const double *in0, ..., double *out0, ...);
    void <name>_batch(long N, const double *in0, ..., double *out0, ...);

(every argument dense, matrices column-major as CasADi stores them; batches
are N blocks one after another).  The library is compiled once and cached by
the hash of the code (see `_compiled.build_library`).
"""
from __future__ import annotations

import hashlib

import casadi

from . import _compiled

__all__ = ["compile_functions"]

#: Work vectors up to this many doubles live on the stack; larger ones are allocated.
STACK_WORK = 4096


def _wrapper(export: str, f: casadi.Function) -> str:
    name = f.name()
    ins = [f"const double *i{k}" for k in range(f.n_in())]
    outs = [f"double *o{k}" for k in range(f.n_out())]
    sz_arg, sz_res, sz_iw, sz_w = f.sz_arg(), f.sz_res(), f.sz_iw(), f.sz_w()
    heap = sz_w > STACK_WORK
    lines = [f"void {export}({', '.join(ins + outs)})", "{"]
    lines.append(f"    const casadi_real *arg[{sz_arg}] = {{0}};")
    lines.append(f"    casadi_real *res[{sz_res}] = {{0}};")
    lines.append(f"    casadi_int iw[{max(1, sz_iw)}];")
    if heap:
        lines.append(f"    casadi_real *w = (casadi_real *)malloc(sizeof(casadi_real) * {sz_w});")
    else:
        lines.append(f"    casadi_real w[{max(1, sz_w)}];")
    lines += [f"    arg[{k}] = i{k};" for k in range(f.n_in())]
    lines += [f"    res[{k}] = o{k};" for k in range(f.n_out())]
    lines.append(f"    {name}(arg, res, iw, w, 0);")
    if heap:
        lines.append("    free(w);")
    lines += ["}", ""]
    batch_args = ", ".join(["long N"] + ins + outs)
    lines += [f"void {export}_batch({batch_args})", "{", "    long k;", "    for (k = 0; k < N; ++k) {"]
    call = [f"i{k} + k * {f.nnz_in(k)}" for k in range(f.n_in())] + [f"o{k} + k * {f.nnz_out(k)}" for k in
                                                                      range(f.n_out())]
    lines += [f"        {export}({', '.join(call)});", "    }", "}", ""]
    return "\n".join(lines)


def compile_functions(functions, stem: str):
    """Compile CasADi SX functions into a cached library; returns the ctypes CDLL.

    Parameters
    ----------
    functions : list of (str, casadi.Function)
        The exported C name of each function, and the function (its outputs
        dense (``casadi.densify``); its name a valid C identifier, unique in the list).
    stem : str
        Names the library in the cache.

    Raises
    ------
    _compiled.CompileError
        If there is no working C compiler or compilation fails.
    """
    cg = casadi.CodeGenerator(stem.replace("-", "_") + ".c", {"with_header": False})
    for _, f in functions:
        cg.add(f)
    code = "#include <stdlib.h>\n" + cg.dump() + "\n" + "\n".join(_wrapper(name, f) for name, f in functions)
    digest = hashlib.sha256(code.encode()).hexdigest()[:20]
    folder = _compiled.cache_dir() / "sources"
    folder.mkdir(parents=True, exist_ok=True)
    source = folder / f"{stem}-{digest}.c"
    if not source.is_file():
        _compiled.write_atomically(source, code)
    return _compiled.load_library(_compiled.build_library([source], [], stem, depends=[]))
