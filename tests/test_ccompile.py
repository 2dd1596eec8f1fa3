"""The project's C code compiled on first use (cubli_mj/ccompile.py): cached by its inputs, written atomically,
and what a killed compile left is removed by the next one."""

from __future__ import annotations

import pytest

from cubli_mj import ccompile


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("CUBLI_MJ_CACHE", str(tmp_path / "cache"))
    ccompile.library.cache_clear()
    yield tmp_path / "cache" / "native"
    ccompile.library.cache_clear()


def test_a_compiled_library_is_cached_and_a_killed_compiles_leftover_removed(tmp_path, cache):
    source = tmp_path / "answer.c"
    source.write_text("int answer(void) { return 42; }\n")
    assert ccompile.library(str(source)).answer() == 42
    (target,) = cache.glob("answer-*.so")
    assert sorted(p.name for p in cache.iterdir()) == [target.name]  # nothing else left
    target.unlink()
    orphan = cache / f".{target.name}.0badf00d.partial"  # a compile killed by kill -9: unlocked, half written
    orphan.write_bytes(b"\x7fELF half")
    ccompile.library.cache_clear()
    assert ccompile.library(str(source)).answer() == 42
    assert sorted(p.name for p in cache.iterdir()) == [target.name]


def test_a_failed_compile_says_why_and_leaves_nothing(tmp_path, cache):
    source = tmp_path / "broken.c"
    source.write_text("int broken(void) { return }\n")
    with pytest.raises(ccompile.NativeUnavailable, match="broken.c"):
        ccompile.library(str(source))
    assert list(cache.iterdir()) == []
