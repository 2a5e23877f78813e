"""Compiled CasADi functions, cached on disk by content, called straight on numpy buffers.

CasADi's SX virtual machine runs the arm's expressions at a few hundred million operations a
second, and turning its DM results into numpy arrays costs about as much again. The generated
C, compiled with -O1 (as fast here as -O2 and built in 1.9 s instead of 2.7 s), is several
times faster, and calling it through ctypes on numpy arrays copies nothing. The shared library
is cached under ``$FLEXMOTION_CACHE`` (default ``~/.cache/flexmotion``), named by a hash of the
generated source: a changed model gets a new build, an unchanged one is reused.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

__all__ = ["cache_dir", "compiler", "NativeFunction", "compiled_functions", "compiled_library", "SIMULATION_FLAGS",
           "loaded_external"]

_REAL_P = ctypes.POINTER(ctypes.c_double)


def cache_dir() -> Path:
    return Path(os.environ.get("FLEXMOTION_CACHE", Path.home() / ".cache" / "flexmotion"))


def compiler() -> str | None:
    """The C compiler to use (``$CC``, else cc, gcc or clang on the path), or None."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return name
    return None


class NativeFunction:
    """A compiled CasADi function with dense inputs and outputs. Called with numpy arrays, it
    returns each output (r, c) as a new C-ordered (c, r) array: CasADi's column-major data as
    it lies in memory, so a mapped function's output k is row block k."""

    def __init__(self, lib: ctypes.CDLL, fn: ca.Function):
        self._fn = getattr(lib, fn.name())
        self._fn.restype = ctypes.c_int
        self.name = fn.name()
        self.in_shapes = [fn.size_in(i) for i in range(fn.n_in())]
        self.out_shapes = [fn.size_out(i) for i in range(fn.n_out())]
        self._arg = (_REAL_P * max(fn.sz_arg(), 1))()
        self._res = (_REAL_P * max(fn.sz_res(), 1))()
        self._iw = (ctypes.c_longlong * max(fn.sz_iw(), 1))()
        self._w = (ctypes.c_double * max(fn.sz_w(), 1))()

    def __call__(self, *inputs) -> list[np.ndarray]:
        keep = []
        for i, (a, (r, c)) in enumerate(zip(inputs, self.in_shapes)):
            a = np.ascontiguousarray(a, dtype=float)
            if a.size != r * c:
                raise ValueError(f"{self.name}: input {i} has {a.size} values, expected {r * c}")
            keep.append(a)
            self._arg[i] = a.ctypes.data_as(_REAL_P)
        outs = [np.empty((c, r)) for r, c in self.out_shapes]
        for i, o in enumerate(outs):
            self._res[i] = o.ctypes.data_as(_REAL_P)
        if self._fn(self._arg, self._res, self._iw, self._w, 0) != 0:
            raise RuntimeError(f"{self.name}: evaluation failed")
        return outs


def compiled_functions(fns: list[ca.Function]) -> tuple[list[NativeFunction], bool]:
    """``fns`` (with dense inputs and outputs) compiled into one shared library, and whether a
    cached build was reused. Raises RuntimeError if there is no C compiler or the build fails."""
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (set CC)")
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator("flexmotion_fns.c", {"with_header": False, "casadi_int": "long long int"})
        for fn in fns:
            gen.add(fn)
        gen.generate(str(Path(tmp)) + os.sep)
        source = Path(tmp) / "flexmotion_fns.c"
        digest = hashlib.sha256(source.read_bytes()).hexdigest()[:20]
        target = cache_dir() / f"fns_{digest}.so"
        reused = target.exists()
        if not reused:
            target.parent.mkdir(parents=True, exist_ok=True)
            partial = target.with_suffix(f".{os.getpid()}.tmp")
            run = subprocess.run([cc, "-O1", "-shared", "-fPIC", "-o", str(partial), str(source), "-lm"],
                                 capture_output=True, text=True)
            if run.returncode != 0:
                raise RuntimeError(f"C build failed: {' '.join(run.stderr.strip().splitlines()[-1:])}")
            os.replace(partial, target)        # atomic: a concurrent run never loads a partial file
    lib = ctypes.CDLL(str(target))
    return [NativeFunction(lib, fn) for fn in fns], reused


def compiled_library(fns: list[ca.Function], stem: str, flags: tuple[str, ...] = ("-O1",)) -> tuple[Path, bool, float]:
    """``fns`` generated into one C file (with CasADi's external-function interface: load each
    with ``ca.external(fn.name(), path)``; a function named ``jac_<name>`` serves as the
    Jacobian of ``<name>``) and compiled with ``flags`` into a shared library cached as
    ``<stem>_<hash of source and flags>.so`` under :func:`cache_dir`. Returns its path,
    whether a cached build was reused and the build time [s] (0 when reused). Raises
    RuntimeError if there is no C compiler or the build fails."""
    import time
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (set CC)")
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator(f"{stem}.c", {"with_header": False})
        for fn in fns:
            gen.add(fn)
        gen.generate(str(Path(tmp)) + os.sep)
        source = Path(tmp) / f"{stem}.c"
        digest = hashlib.sha256(source.read_bytes() + " ".join(flags).encode()).hexdigest()[:20]
        target = cache_dir() / f"{stem}_{digest}.so"
        if target.exists():
            return target, True, 0.0
        target.parent.mkdir(parents=True, exist_ok=True)
        partial = target.with_suffix(f".{os.getpid()}.tmp")
        run = subprocess.run([cc, *flags, "-shared", "-fPIC", "-o", str(partial), str(source), "-lm"],
                             capture_output=True, text=True)
        if run.returncode != 0:
            partial.unlink(missing_ok=True)
            raise RuntimeError(f"C build failed: {' '.join(run.stderr.strip().splitlines()[-1:])}")
        os.replace(partial, target)        # atomic: a concurrent run never loads a partial file
    return target, False, time.perf_counter() - t0


# C flags of the simulations' compiled right-hand sides (exact.py, simulate.py), measured on the
# paper's arm (µs per right-hand side inside CVODES, and build time): -O0 15 µs; -O1 8.6 µs,
# 2.2 s; -O2, -O3 no faster and slower to build; -fno-math-errno lets sqrt inline (IEEE sqrt
# either way: the same numbers) and takes -O1 to ~6 µs. No -ffast-math or -march: the results
# would change or the cache would not travel between machines.
SIMULATION_FLAGS = ("-O1", "-fno-math-errno")


def loaded_external(store: dict, key, functions, stem: str, name: str,
                    options: dict | None = None) -> tuple[ca.Function, dict]:
    """The CasADi external Function ``name`` from the library of ``functions()`` (a callable
    returning the ca.Functions, built only when needed) compiled by :func:`compiled_library`
    with :data:`SIMULATION_FLAGS`, and {"cache_hit", "build_s", "load_s", "library"}. Loaded
    once per ``key`` of ``store`` (the caller's in-process memo): later calls get the same
    Function with cache_hit True and no build or load time. A failed build raises RuntimeError,
    and is remembered in ``store`` so the process does not retry it."""
    import time
    if key not in store:
        t0 = time.perf_counter()
        try:
            path, reused, build_s = compiled_library(functions(), stem, SIMULATION_FLAGS)
            native = ca.external(name, str(path), options or {})
        except RuntimeError as exc:
            store[key] = exc
        else:
            store[key] = (native, {"cache_hit": reused, "build_s": build_s, "library": str(path),
                                   "load_s": time.perf_counter() - t0 - build_s})
    got = store[key]
    if isinstance(got, Exception):
        raise RuntimeError(str(got))
    native, info = got
    out = dict(info)
    info.update(cache_hit=True, build_s=0.0, load_s=0.0)    # later uses reuse the loaded library
    return native, out
