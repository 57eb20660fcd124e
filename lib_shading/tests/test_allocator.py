"""Freed memory back to the system (allocator.release_freed): in a child
process with glibc, arrays freed by a worker thread stay resident until
release_freed hands them back."""

import os
import subprocess
import sys
import textwrap

import pytest

from lib_shading import allocator

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

CHILD = textwrap.dedent("""
    import sys, threading
    import numpy as np
    sys.path.insert(0, sys.argv[1])
    from lib_shading import allocator

    def resident_mb():
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * 4096 / 2**20

    def work():
        # One large array freed lifts glibc's threshold for its heaps; then
        # 60 arrays of 4 MB in this thread's heap, all freed but the last
        # (which keeps the heap from shrinking from its top by itself).
        del_me = np.ones(24 << 20, np.uint8)
        del del_me
        arrays = [np.ones(4 << 20, np.uint8) for _ in range(60)]
        keep.append(arrays.pop())
        del arrays[:]

    keep = []
    t = threading.Thread(target=work)
    t.start()
    t.join()
    before = resident_mb()
    asked = allocator.release_freed()
    after = resident_mb()
    print(asked, round(before), round(after))
""")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's heaps: Linux")
def test_release_freed_returns_what_a_thread_freed():
    out = subprocess.run([sys.executable, "-c", CHILD, ROOT], capture_output=True, text=True, check=True).stdout
    asked, before, after = out.split()
    if asked != "True":
        pytest.skip("no glibc malloc_trim here")
    assert int(before) - int(after) > 150          # most of the 236 MB freed came back


def test_release_freed_is_safe_to_call_anywhere():
    assert allocator.release_freed() in (True, False)
    assert allocator.release_freed() in (True, False)   # again: the function is looked up once


HEAPS_CHILD = textwrap.dedent("""
    import ctypes, os, sys, tempfile, threading
    sys.path.insert(0, sys.argv[1])
    from lib_shading import allocator

    libc = ctypes.CDLL(None)
    libc.fopen.restype = ctypes.c_void_p
    libc.fopen.argtypes = [ctypes.c_char_p, ctypes.c_char_p]
    libc.fclose.argtypes = [ctypes.c_void_p]
    libc.malloc_info.argtypes = [ctypes.c_int, ctypes.c_void_p]
    libc.malloc.restype = ctypes.c_void_p
    libc.malloc.argtypes = [ctypes.c_size_t]
    libc.free.argtypes = [ctypes.c_void_p]

    def heaps():
        # glibc's own account of its heaps (malloc_info: one <heap nr=...> per arena).
        path = os.path.join(tempfile.mkdtemp(), "info.xml")
        fp = libc.fopen(path.encode(), b"w")
        libc.malloc_info(0, fp)
        libc.fclose(fp)
        with open(path) as f:
            return f.read().count("<heap nr=")

    def work():
        libc.free(libc.malloc(1 << 16))              # this thread's first allocation picks its heap

    asked = allocator.one_heap() if sys.argv[2] == "one" else None
    before = heaps()
    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    print(asked, before, heaps(), allocator.release_for_threads())
""")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's heaps: Linux")
def test_one_heap_keeps_new_threads_on_the_heaps_there_are():
    def run(how):
        out = subprocess.run([sys.executable, "-c", HEAPS_CHILD, ROOT, how], capture_output=True, text=True,
                             check=True).stdout
        asked, before, after, trimmed = out.split()
        return asked, int(before), int(after), trimmed

    asked, before, after, trimmed = run("one")
    if asked != "True":
        pytest.skip("no glibc mallopt here")
    _, default_before, default_after, default_trimmed = run("default")
    assert default_after > default_before          # by default each new thread gets a heap of its own
    assert after == before                         # with one_heap none does
    assert (default_trimmed, trimmed) == ("True", "False")   # and what is freed stays for the next thread
