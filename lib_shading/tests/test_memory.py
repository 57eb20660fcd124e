"""lib_shading.memory: the check against the memory available, and where that figure comes from."""

import pytest

from lib_shading import memory
from lib_shading.lighting import ShadingError


def test_parts_add_up_and_grow_with_what_they_count():
    a = memory.estimate("RENDER", 1000, width=640, height=360)
    assert a.total == sum(a.parts.values())
    assert memory.estimate("RENDER", 2000, width=640, height=360).total > a.total
    assert memory.estimate("RENDER", 1000, width=640, height=360, supersample=2).total > a.total
    assert memory.estimate("RENDER", 1000, width=640, height=360, keep=True).total > a.total
    t = memory.estimate("TEXTURE", 1000, resolution=1024)
    assert memory.estimate("TEXTURE", 1000, resolution=2048).total > t.total
    v = memory.estimate("VERTEX_COLORS", 1000)
    assert memory.estimate("VERTEX_COLORS", 3000).total > v.total
    with pytest.raises(ValueError):
        memory.estimate("SCULPT", 1)


def test_check_refuses_above_what_is_free_only():
    est = memory.estimate("TEXTURE", 8_000_000, resolution=8192)
    memory.check(est, free=est.total)
    memory.check(est, ignore=True, free=0)
    with pytest.raises(memory.MemoryLimitError) as err:
        memory.check(est, free=est.total - 1, target="TEXTURE")
    assert isinstance(err.value, ShadingError)
    text = str(err.value)
    assert "8192x8192 texture of 8,000,000 triangles" in text and "Decimate" in text and "resolution" in text
    assert f"{est.total / (1 << 30):.1f} GB" in text and "No Memory Limit" in text


def test_not_known_means_no_check(monkeypatch):
    monkeypatch.delenv(memory.ENV_AVAILABLE, raising=False)
    monkeypatch.setattr(memory, "_MEMINFO", "/nonexistent/meminfo")
    assert memory.available() is None
    memory.check(memory.estimate("RENDER", 10 ** 9, width=16384, height=16384))


def test_available_reads_meminfo_or_the_forced_figure(monkeypatch, tmp_path):
    info = tmp_path / "meminfo"
    info.write_text("MemTotal:       16000000 kB\nMemFree:          100000 kB\nMemAvailable:    1234567 kB\n")
    monkeypatch.setattr(memory, "_MEMINFO", str(info))
    monkeypatch.delenv(memory.ENV_AVAILABLE, raising=False)
    assert memory.available() == 1234567 * 1024
    for text, want in (("2G", 2 << 30), ("500M", 500 << 20), ("1.5k", 1536), ("4096", 4096), ("3 GB", 3 << 30)):
        monkeypatch.setenv(memory.ENV_AVAILABLE, text)
        assert memory.available() == want, text
    monkeypatch.setenv(memory.ENV_AVAILABLE, "lots")
    with pytest.raises(ShadingError, match="SHADING_LAB_MEMORY_AVAILABLE"):
        memory.available()
