"""Finding the shared models (``shared/models``) from the working directory, the checkout or
$DOFSPLAT_SHARED, as an installed package must (``pip install .``, then ``dofsplat bench``)."""

import pytest

from dofsplat.shared import find_shared, not_found_note, shared_places


@pytest.fixture
def layout(tmp_path):
    """work/shared/models beside work/repo (the checkout) and work/repo/sub (a subfolder)."""
    (tmp_path / "shared" / "models").mkdir(parents=True)
    (tmp_path / "repo" / "sub").mkdir(parents=True)
    (tmp_path / "elsewhere" / "deep").mkdir(parents=True)
    return tmp_path


def test_found_beside_the_working_directory(layout):
    assert find_shared(layout / "repo", {}, None) == layout / "shared"


def test_found_in_the_working_directory(layout):
    assert find_shared(layout, {}, None) == layout / "shared"


def test_found_beside_the_checkout_from_anywhere(layout):
    cwd = layout / "elsewhere" / "deep"
    assert find_shared(cwd, {}, None) is None
    assert find_shared(cwd, {}, layout / "repo") == layout / "shared"


def test_the_environment_variable_alone_is_used_when_set(layout):
    other = layout / "elsewhere"
    (other / "models").mkdir()
    assert find_shared(layout / "repo", {"DOFSPLAT_SHARED": str(other)}, None) == other
    assert find_shared(layout / "repo", {"DOFSPLAT_SHARED": str(layout / "nope")},
                       layout / "repo") is None


def test_a_shared_folder_without_models_does_not_count(tmp_path):
    (tmp_path / "shared").mkdir()
    assert find_shared(tmp_path, {}, None) is None


def test_the_note_names_every_place_looked_in_on_one_line(layout):
    cwd = layout / "elsewhere" / "deep"
    note = not_found_note(cwd, {}, layout / "repo")
    assert "\n" not in note
    for place in shared_places(cwd, {}, layout / "repo"):
        assert str(place) in note
    assert [str(p) for p in shared_places(cwd, {}, layout / "repo")] == [
        str(cwd / "shared"), str(layout / "elsewhere" / "shared"), str(layout / "shared")]
    assert "DOFSPLAT_SHARED" in note


def test_bench_notes_where_it_looked_for_the_default_scan(layout, monkeypatch):
    from dofsplat.bench.scenes import scan_scene_or_note

    monkeypatch.chdir(layout / "elsewhere" / "deep")
    notes: list[str] = []
    assert scan_scene_or_note(None, 8, 6, notes) is None
    assert notes == [f"scan scene skipped: {not_found_note()}"]
    assert str(layout / "elsewhere" / "deep" / "shared") in notes[0]
