"""Compiled stage functions: C code of one stage function and of the derivatives the NLP needs,
built once into a shared library and cached.

Why the stage and not the NLP: compiling the whole NLP wrote a 29 MB C file that took gcc
5.4 min at -O1 (docs/notes.md, *Compiling the whole NLP*). One stage function with its
derivatives is a few MB and compiles in seconds; every interval of every grid calls the same
library.

What goes in the library: CasADi's external-function convention looks up derivatives by name.
For a function ``F`` the library holds ``F``, ``jac_F`` (Jacobian of all outputs: the
constraint Jacobian), ``adj1_F`` (one reverse sweep: the Lagrangian gradient) and
``jac_adj1_F`` (its Jacobian: the Lagrangian Hessian). Measured: without ``jac_adj1_F`` the
MX Hessian cannot be built.

The cache key is the SHA-256 of the function's CasADi serialisation (a function of the model:
vessel, tanks, smoothing widths; 2 ms to make), what the library holds, the compiler command
and the CasADi version: an edited scenario gets a new library and an unchanged one reuses the
old, whatever its file name. The C source is generated only for a library to build (0.3 s a
grid, which every NLP paid when the key was the source's hash).
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import casadi as ca

#: gcc -O1: at -O0 the stage library compiled in 2.8 s but ran 2.9x slower; -O2 took twice as
#: long to compile as -O1 for 0-5 % (measured on the default boat's point function).
FLAGS = ("-O1", "-fPIC", "-shared")


#: What ``source`` puts in a library (the function and the derivatives the NLP asks of it):
#: part of the cache key, to be changed with ``source``.
LIBRARY_FORMAT = "F, jac_F, adj1_F, jac_adj1_F (1)"

#: gcc -O1 on the point library, seconds per MB of C, on the 2-core CI machines of this
#: project: 12 s for the default boat's 2.2 MB on an Intel Xeon, 21 s on an AMD EPYC (quiet;
#: a loaded machine takes longer): the compile notice's range.
GCC_S_PER_MB = (5.5, 10.0)


class CompileError(RuntimeError):
    """No C compiler, or the compiler failed."""


def cache_dir() -> Path:
    """``$SUBOPT_CACHE_DIR``, else ``$XDG_CACHE_HOME/subopt``, else ``~/.cache/subopt``."""
    env = os.environ.get("SUBOPT_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "subopt"


def compiler() -> str:
    """The C compiler: ``$CC``, else gcc, else cc."""
    for c in (os.environ.get("CC"), "gcc", "cc"):
        if c and shutil.which(c):
            return c
    raise CompileError("no C compiler found (set CC, or use derivatives: sx)")


def source(fun: ca.Function) -> str:
    """C code of fun and the derivatives the NLP asks of it."""
    adj = fun.reverse(1)
    with tempfile.TemporaryDirectory() as d:
        name = f"{fun.name()}_lib.c"
        cg = ca.CodeGenerator(name, {"with_header": False})
        for f in (fun, fun.jacobian(), adj, adj.jacobian()):
            cg.add(f)
        cwd = os.getcwd()
        try:
            os.chdir(d)   # CodeGenerator writes into the working directory
            cg.generate()
        finally:
            os.chdir(cwd)
        return Path(d, name).read_text()


def compiled(fun: ca.Function, log=None) -> tuple[ca.Function, dict]:
    """fun as an external function from a cached, compiled library; and what it cost. ``log``:
    a ``progress.Reporter``, told before a compile.

    Returns (function, info) with info = {"library", "cached", "codegen_s", "compile_s"}.
    """
    t0 = time.perf_counter()
    cc = compiler()
    key = hashlib.sha256("\0".join([fun.serialize(), LIBRARY_FORMAT, cc, *FLAGS,
                                    ca.__version__]).encode()).hexdigest()[:20]
    d = cache_dir()
    lib = d / f"{fun.name()}_{key}.so"
    info = {"library": str(lib), "cached": lib.exists(), "codegen_s": 0.0, "compile_s": 0.0}
    if not lib.exists():
        src = source(fun)   # only for a library to build: 0.3 s for the default boat's
        info["codegen_s"] = time.perf_counter() - t0
        d.mkdir(parents=True, exist_ok=True)
        if log is not None:
            lo, hi = (max(5, round(k * len(src) / 1e6 / 5) * 5) for k in GCC_S_PER_MB)
            log.notice(f"compiling the model for these free valves, once: {len(src) / 1e6:.1f} "
                       f"MB of C, about {lo:.0f}-{hi:.0f} s "
                       f"of {cc} (cached in {d})")
        t1 = time.perf_counter()
        with tempfile.TemporaryDirectory(dir=d) as tmp:
            c_file, so_tmp = Path(tmp, "stage.c"), Path(tmp, "stage.so")
            c_file.write_text(src)
            run = subprocess.run([cc, *FLAGS, str(c_file), "-o", str(so_tmp), "-lm"],
                                 capture_output=True, text=True)
            if run.returncode != 0:
                msg = (run.stderr.strip().splitlines() or ["(no message)"])[-1]
                raise CompileError(f"{cc} failed on {fun.name()}: {msg}")
            os.replace(so_tmp, lib)   # atomic: a concurrent run sees all of it or nothing
        info["compile_s"] = time.perf_counter() - t1
    ext = ca.external(fun.name(), str(lib), {"enable_fd": False})
    return ext, info


def merged_info(infos: list[dict]) -> dict:
    """The compile record of a whole solve from its NLPs' (a coarse grid's, then the answer's,
    which finds the library the first one compiled): ``cached`` only if no NLP compiled, the
    code generation and compile times summed, a fallback kept."""
    infos = [i for i in infos if i]
    if not infos:
        return {}
    out = dict(infos[-1])
    libs = [i for i in infos if "library" in i]
    if libs:
        out["cached"] = all(i.get("cached", True) for i in libs)
        out["codegen_s"] = sum(i.get("codegen_s", 0.0) for i in libs)
        out["compile_s"] = sum(i.get("compile_s", 0.0) for i in libs)
    fallback = next((i["fallback"] for i in infos if "fallback" in i), None)
    if fallback is not None:
        out["fallback"] = fallback
    return out

