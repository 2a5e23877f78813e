"""Compiled CasADi functions, cached on disk by content.

CasADi's SX virtual machine runs the arm's expressions at a few hundred million operations a
second; generated C compiled with -O2 runs them several times faster. The build takes a few
seconds, so the shared library is cached under ``$FLEXMOTION_CACHE`` (default
``~/.cache/flexmotion``), named by a hash of the generated source: a changed model gets a new
build, an unchanged one is reused.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca


def cache_dir() -> Path:
    return Path(os.environ.get("FLEXMOTION_CACHE", Path.home() / ".cache" / "flexmotion"))


def compiler() -> str | None:
    """The C compiler to use (``$CC``, else cc or gcc on the path), or None."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return name
    return None


def compiled_functions(fns: list[ca.Function], tag: str = "") -> tuple[list[ca.Function], bool]:
    """``fns`` compiled into one shared library, as external functions, and whether a cached
    build was reused. Raises RuntimeError if there is no C compiler or the build fails."""
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (set CC); run without compilation")
    name = "_".join(f.name() for f in fns)
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        for fn in fns:
            gen.add(fn)
        source = Path(tmp) / f"{name}.c"
        gen.generate(str(Path(tmp)) + os.sep)
        text = source.read_text()
        digest = hashlib.sha256((text + tag).encode()).hexdigest()[:20]
        target = cache_dir() / f"{name}_{digest}.so"
        reused = target.exists()
        if not reused:
            target.parent.mkdir(parents=True, exist_ok=True)
            partial = target.with_suffix(f".{os.getpid()}.tmp")
            cmd = [cc, "-O2", "-shared", "-fPIC", "-o", str(partial), str(source), "-lm"]
            run = subprocess.run(cmd, capture_output=True, text=True)
            if run.returncode != 0:
                raise RuntimeError(f"C build failed: {run.stderr.strip().splitlines()[-1:]}")
            os.replace(partial, target)        # atomic: concurrent runs never load a partial file
    return [ca.external(f.name(), str(target)) for f in fns], reused
