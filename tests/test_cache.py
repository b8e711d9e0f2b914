"""The LOD cache: bounded by size, least recently used entries evicted, atomic writes, the
``dofsplat cache`` command, and a test session that never writes into the user's cache."""

import os
import subprocess
import sys

import numpy as np
import pytest

from dofsplat import cache, lod
from dofsplat.errors import DofsplatError
from dofsplat.surfels.shapes import plane


@pytest.fixture
def folder(tmp_path, monkeypatch):
    monkeypatch.setenv("DOFSPLAT_CACHE_DIR", str(tmp_path))
    return tmp_path / "lod"


def _write(name: str, size: int, used: float) -> None:
    path = cache.entries_dir() / f"{name}.npz"
    cache.write_entry(path, lambda f: f.write(b"x" * size), cache.max_bytes())
    os.utime(path, (used, used))


def test_the_session_cache_is_a_temporary_folder(temporary_cache):
    assert cache.cache_dir() == temporary_cache
    assert not temporary_cache.is_relative_to(os.path.expanduser("~/.cache"))


@pytest.mark.parametrize(("text", "expected"), [
    ("", cache.DEFAULT_MAX_BYTES), ("12345", 12345), ("500M", 500 * 1024**2),
    ("2G", 2 * 1024**3), ("3kib", 3 * 1024), ("0", 0)])
def test_max_bytes_reads_the_environment(monkeypatch, text, expected):
    monkeypatch.setenv("DOFSPLAT_CACHE_MAX_BYTES", text)
    assert cache.max_bytes() == expected


def test_a_bad_limit_is_a_one_line_error_before_the_build(folder, monkeypatch):
    monkeypatch.setenv("DOFSPLAT_CACHE_MAX_BYTES", "lots")
    with pytest.raises(DofsplatError, match="DOFSPLAT_CACHE_MAX_BYTES"):
        cache.max_bytes()
    monkeypatch.setattr(lod, "build_hierarchy", lambda s: pytest.fail("built"))
    with pytest.raises(DofsplatError, match="DOFSPLAT_CACHE_MAX_BYTES"):
        lod.load_or_build(plane(size=(0.5, 0.5), spacing=0.05))


def test_writes_evict_the_least_recently_used_entries(folder, monkeypatch):
    monkeypatch.setenv("DOFSPLAT_CACHE_MAX_BYTES", "300")
    for i, name in enumerate("abc"):
        _write(name, 100, used=1000.0 + i)
    cache.touch(folder / "a.npz")  # a was written first, but used last
    _write("d", 100, used=2e9)
    assert sorted(e.path.stem for e in cache.entries()) == ["a", "c", "d"]
    assert sum(e.size for e in cache.entries()) <= 300


def test_an_entry_larger_than_the_limit_is_not_kept(folder, monkeypatch):
    monkeypatch.setenv("DOFSPLAT_CACHE_MAX_BYTES", "50")
    _write("small", 40, used=1000.0)
    cache.write_entry(folder / "big.npz", lambda f: f.write(b"x" * 100), 50)
    assert [e.path.stem for e in cache.entries()] == ["small"]


def test_a_zero_limit_keeps_nothing(folder, monkeypatch):
    monkeypatch.setenv("DOFSPLAT_CACHE_MAX_BYTES", "0")
    lod.load_or_build(plane(size=(0.5, 0.5), spacing=0.05))
    assert not folder.exists() or not list(folder.iterdir())


def test_a_failed_write_leaves_nothing(folder):
    def broken(f):
        f.write(b"half")
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError):
        cache.write_entry(folder / "e.npz", broken, 1000)
    assert list(folder.iterdir()) == []


def test_a_read_touches_its_entry(folder):
    surfels = plane(size=(0.5, 0.5), spacing=0.05)
    lod.load_or_build(surfels)
    path = lod.cache_path(surfels)
    os.utime(path, (1000.0, 1000.0))
    lod.load_or_build(surfels)
    assert path.stat().st_mtime > 1e9


def test_the_key_follows_the_build_parameters(monkeypatch):
    surfels = plane(size=(0.5, 0.5), spacing=0.05)
    key = lod.content_key(surfels)
    assert lod.content_key(plane(size=(0.5, 0.5), spacing=0.05)) == key
    for name, value in (("ROOT_NODES", 32), ("MIN_REDUCTION", 0.8), ("MAX_LEVELS", 8),
                        ("SIGMA_PER_RADIUS", 0.5)):
        with monkeypatch.context() as patch:
            patch.setattr(lod, name, value)
            assert lod.content_key(surfels) != key, name
    assert lod.content_key(surfels) == key


def test_the_key_follows_the_builders_code_and_version(tmp_path, monkeypatch):
    builder = tmp_path / "edited_builder.py"
    builder.write_text("LEVELS = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    before = lod.builder_digest(("edited_builder",))
    builder.write_text("LEVELS = 2\n")
    lod.builder_digest.cache_clear()
    edited = lod.builder_digest(("edited_builder",))
    assert edited != before
    monkeypatch.setattr(lod, "VERSION", "9.9.9")
    lod.builder_digest.cache_clear()
    assert lod.builder_digest(("edited_builder",)) != edited
    monkeypatch.undo()
    lod.builder_digest.cache_clear()
    surfels = plane(size=(0.5, 0.5), spacing=0.05)
    key = lod.content_key(surfels)
    monkeypatch.setattr(lod, "builder_digest", lambda: "an edited builder")
    assert lod.content_key(surfels) != key


def _cli(*args: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "dofsplat.cli", "cache", *args],
                          capture_output=True, text=True, env={**os.environ, **env}, timeout=120)


def test_cache_info_and_clear_commands(tmp_path):
    env = {"DOFSPLAT_CACHE_DIR": str(tmp_path), "DOFSPLAT_CACHE_MAX_BYTES": "1G"}
    entries = tmp_path / "lod"
    entries.mkdir()
    for name in ("a", "b"):
        (entries / f"{name}.npz").write_bytes(np.zeros(256, np.uint8).tobytes())
    (entries / ".a.npz.x1y2.tmp").write_bytes(b"partial")
    (entries / "notes.txt").write_text("not a cache entry")

    info = _cli("info", env=env)
    assert info.returncode == 0, info.stderr
    assert f"folder: {entries}" in info.stdout
    assert "entries: 2" in info.stdout and "size: 512 bytes" in info.stdout
    assert f"limit: {1024**3} bytes" in info.stdout

    clear = _cli("clear", env=env)
    assert clear.returncode == 0, clear.stderr
    assert "removed 2 entries" in clear.stdout
    assert sorted(p.name for p in entries.iterdir()) == ["notes.txt"]
    assert "entries: 0" in _cli("info", env=env).stdout


def test_cache_command_reports_a_bad_limit_in_one_line(tmp_path):
    proc = _cli("info", env={"DOFSPLAT_CACHE_DIR": str(tmp_path),
                             "DOFSPLAT_CACHE_MAX_BYTES": "-1"})
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines() == [
        "dofsplat: error: DOFSPLAT_CACHE_MAX_BYTES: expected bytes, e.g. 2000000000 or 2G "
        "(got '-1')"]
