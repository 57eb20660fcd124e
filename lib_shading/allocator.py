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

A process that runs one large shade and exits (the command line's
``shade``) can also have its threads share one heap (:func:`one_heap`), so
that what one thread frees the next one reuses.

Elsewhere (no glibc: macOS, Windows, musl) they do nothing.
"""

from __future__ import annotations

import ctypes
import sys


def _glibc(name: str, argtypes):
    """glibc's function ``name`` in the C library the process runs on (a
    ctypes function, looked up once, at import: a ``dlsym``), or None where
    there is none."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        fn = getattr(ctypes.CDLL(None), name)
    except (OSError, AttributeError):
        return None
    fn.argtypes, fn.restype = argtypes, ctypes.c_int
    return fn


_TRIM = _glibc("malloc_trim", [ctypes.c_size_t])
_MALLOPT = _glibc("mallopt", [ctypes.c_int, ctypes.c_int])
#: ``mallopt``'s parameter for the most heaps ("arenas") the threads allocate from (glibc's ``M_ARENA_MAX``).
_M_ARENA_MAX = -8


#: Whether :func:`one_heap` is in effect.
_ONE_HEAP = False


def release_freed() -> bool:
    """Return the memory ``malloc`` holds freed to the system (see the module
    docstring); True if anything could be asked (glibc), else False. Safe
    from any thread, at any time: it frees nothing in use."""
    if _TRIM is None:
        return False
    _TRIM(0)
    return True


def one_heap() -> bool:
    """Have the threads started from now on allocate from the heaps that
    exist already, not each from a new heap of its own (glibc's
    ``mallopt(M_ARENA_MAX, 1)``); True if it could be asked (glibc), else
    False.

    For a process that runs one large shade and exits (the command line's
    ``shade``, before it opens the scene): the set-up's memory, once freed,
    is then reused by the bands' threads, where each thread's own heap would
    take fresh pages from the system, which the kernel clears first (at
    7,991,928 triangles that clearing was a fifth of all the CPU time). It
    holds for the whole process, Blender's own threads included, so it is
    never asked from inside Blender's window. Where glibc has already fixed
    its number of heaps (many threads started before), it changes nothing.
    """
    global _ONE_HEAP
    if _MALLOPT is None:
        return False
    _ONE_HEAP = _ONE_HEAP or bool(_MALLOPT(_M_ARENA_MAX, 1))
    return _ONE_HEAP


def release_for_threads() -> bool:
    """:func:`release_freed` before other threads allocate (the bands, after
    the set-up), where each thread has a heap of its own; nothing (False)
    once :func:`one_heap` is in effect: the other threads then reuse what
    was freed, and handing it back would only make their arrays take fresh
    pages (Blender's own large blocks, which the heaps never hold, still
    need :func:`release_freed`)."""
    return False if _ONE_HEAP else release_freed()
