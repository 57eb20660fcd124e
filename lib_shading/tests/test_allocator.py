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
