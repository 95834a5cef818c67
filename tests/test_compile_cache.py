"""The compiled cache is thrown away when any kernel source changes (numba itself checks only
each function's own file, so a caller could keep a stale copy of a constant from another)."""

from __future__ import annotations

from pathlib import Path

from quadpilot.core._jit import STAMP, forget_stale_cache


def test_the_cache_is_forgotten_when_any_source_changes(tmp_path: Path) -> None:
    (tmp_path / "layout.py").write_text("SIZE = 32\n")
    (tmp_path / "kernel.py").write_text("def f(): pass\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    compiled = [cache / "kernel.f-1.py311.nbi", cache / "kernel.f-1.py311.1.nbc"]
    for path in compiled:
        path.write_bytes(b"old")
    bytecode = cache / "kernel.cpython-311.pyc"
    bytecode.write_bytes(b"kept")
    assert forget_stale_cache(tmp_path)  # no stamp yet: nothing known about this cache
    assert not any(path.exists() for path in compiled) and bytecode.exists()
    assert (cache / STAMP).exists()
    for path in compiled:
        path.write_bytes(b"new")
    assert not forget_stale_cache(tmp_path)  # nothing changed: the cache is kept
    assert all(path.exists() for path in compiled)
    (tmp_path / "layout.py").write_text("SIZE = 40\n")  # only the other file changed
    assert forget_stale_cache(tmp_path)
    assert not any(path.exists() for path in compiled)
