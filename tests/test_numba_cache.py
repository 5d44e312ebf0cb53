"""The stale-cache guard: a changed kernel source drops the package's numba cache files."""

from pftrack._numba_cache import invalidate_if_changed


def test_cache_files_removed_only_when_sources_change(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    (tmp_path / "_a.py").write_text("x = 1\n")
    (tmp_path / "_b.py").write_text("y = 2\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    (cache / "_a.k-1.py311.nbi").write_bytes(b"i")
    (cache / "_a.k-1.py311.1.nbc").write_bytes(b"c")
    assert invalidate_if_changed(tmp_path, ["_a.py", "_b.py"])  # no stamp yet: cleared
    assert not list(cache.glob("*.nb*"))
    (cache / "_a.k-1.py311.nbi").write_bytes(b"i")
    assert not invalidate_if_changed(tmp_path, ["_a.py", "_b.py"])  # unchanged: kept
    assert list(cache.glob("*.nbi"))
    (tmp_path / "_b.py").write_text("y = 3\n")  # only the helper module changed
    assert invalidate_if_changed(tmp_path, ["_a.py", "_b.py"])
    assert not list(cache.glob("*.nb*"))
