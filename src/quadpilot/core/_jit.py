"""The one place that says how quadpilot compiles its kernels.

Every kernel is compiled in nopython mode and cached on disk, so that only the first run after an
install pays the compile time.  ``error_model="numpy"`` lets a division by zero give ``inf`` (which
the loops then catch as a non-finite state) instead of raising inside compiled code.  ``fastmath``
is deliberately off: it would let the compiler assume that no NaN ever appears, and the divergence
checks rely on seeing them.  ``NUMBA_DISABLE_JIT=1`` runs the same code as plain Python.
The cache beside the sources is thrown away whole when any of them changes
(:func:`forget_stale_cache`).
"""

import hashlib
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, cast

import numba

F = TypeVar("F", bound=Callable[..., Any])

CORE = Path(__file__).resolve().parent
STAMP = "quadpilot-core.sha256"


def forget_stale_cache(folder: Path = CORE) -> bool:
    """Delete the compiled cache of the kernels in ``folder`` if any of its sources changed
    since it was written; returns whether it did.

    numba checks only each function's own file, so a caller compiled against constants or
    functions of another file (an index of the memory layout, a law it calls) would keep its
    stale copy when only that other file changed: a silent wrong result.  The cache beside the
    sources (``__pycache__``) is therefore stamped with a digest of every source here and
    thrown away whole when the digest changes.  A cache that numba keeps elsewhere (a package
    installed read-only) is left alone: an install writes every file anew, which numba notices.
    """
    digest = hashlib.sha256()
    for source in sorted(folder.glob("*.py")):
        digest.update(source.name.encode())
        digest.update(source.read_bytes())
    cache = folder / "__pycache__"
    stamp = cache / STAMP
    try:
        if stamp.read_text(encoding="ascii") == digest.hexdigest():
            return False
    except OSError:
        pass
    try:
        for compiled in [*cache.glob("*.nbi"), *cache.glob("*.nbc")]:
            compiled.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest.hexdigest(), encoding="ascii")
    except OSError:  # a folder we may not write: numba caches elsewhere
        return False
    return True


forget_stale_cache()


def jit(function: F) -> F:
    """Compile ``function`` with quadpilot's kernel options, keeping its type for mypy."""
    return cast(F, numba.njit(cache=True, error_model="numpy")(function))


def jit_inline(function: F) -> F:
    """As :func:`jit`, inlined into its callers by numba itself, so that a small function on the
    per-step path that takes arrays costs no call (and no reference counting of its arrays)."""
    return cast(F, numba.njit(cache=True, error_model="numpy", inline="always")(function))


def jit_parallel(function: F) -> F:
    """As :func:`jit`, with ``numba.prange`` loops spread over the machine's cores."""
    return cast(F, numba.njit(cache=True, error_model="numpy", parallel=True)(function))
