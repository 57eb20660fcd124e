"""Freed memory back to the system, between the stages of a large shade.

On Linux, glibc's ``malloc`` keeps what a program frees in its heaps for
later use, and returns little of it by itself: arrays of up to 32 MB (at 8M
triangles, every per-vertex float64 column) live there, and each thread
has its heap of its own. After the set-up of a dense render that is
hundreds of megabytes the process holds but no array uses (measured at
7,991,928 triangles: 2621 MB resident before the bands, 2061 MB after
:func:`release_freed`). :func:`release_freed` hands it back (glibc's
``malloc_trim``) before the bands allocate anew, so that it does not add
to the peak, and leaves the program's arrays alone.

Elsewhere (no glibc: macOS, Windows, musl) it does nothing.
"""

from __future__ import annotations

import ctypes
import sys


def _malloc_trim():
    """glibc's ``malloc_trim`` in the C library the process runs on (a
    ctypes function, looked up once, at import: a ``dlsym``), or None where
    there is none."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        fn = ctypes.CDLL(None).malloc_trim
    except (OSError, AttributeError):
        return None
    fn.argtypes, fn.restype = [ctypes.c_size_t], ctypes.c_int
    return fn


_TRIM = _malloc_trim()


def release_freed() -> bool:
    """Return the memory ``malloc`` holds freed to the system (see the module
    docstring); True if anything could be asked (glibc), else False. Safe
    from any thread, at any time: it frees nothing in use."""
    if _TRIM is None:
        return False
    _TRIM(0)
    return True
