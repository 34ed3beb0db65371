"""Atomic writes: a failing writer leaves the old file intact and no temp files behind."""

import pytest

from lcil.files import atomic_copy, atomic_path, atomic_write_json, atomic_write_text


def test_failed_write_keeps_the_previous_version(tmp_path):
    target = tmp_path / "metrics.json"
    atomic_write_json(target, {"epoch": 1})
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        with open(tmp, "w") as f:
            f.write('{"epoch": 2, "trunc')
        raise RuntimeError("killed mid-write")
    assert target.read_text() == '{\n  "epoch": 1\n}\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metrics.json"]


def test_temp_name_keeps_the_suffix_and_folder_is_created(tmp_path):
    target = tmp_path / "sub" / "map.png"
    with atomic_path(target) as tmp:
        assert tmp.endswith(".png") and str(target.parent) in tmp
        open(tmp, "wb").close()
    assert target.exists()


def test_text_and_copy(tmp_path):
    atomic_write_text(tmp_path / "a.txt", "żółw\n")
    atomic_copy(tmp_path / "a.txt", tmp_path / "b.txt")
    assert (tmp_path / "b.txt").read_text(encoding="utf-8") == "żółw\n"
