"""Crash-safe output folders: staged, swapped in whole, the old folder intact on failure."""

from __future__ import annotations

import os

import pytest

from romsynth.core.output import MANIFEST, FolderRefused, OutputFolder, tree_files, write_manifest


def _previous(final, **files) -> None:
    """A folder a previous run wrote (it carries its manifest)."""
    with OutputFolder(final) as folder:
        for name, text in files.items():
            (folder.path / name.replace("__", ".")).write_text(text)
        folder.commit()


def test_commit_replaces_the_whole_folder(tmp_path) -> None:
    final = tmp_path / "out"
    _previous(final, stale__txt="old run")
    with OutputFolder(final) as folder:
        (folder.path / "certificate.json").write_text("new")
        assert not (final / "certificate.json").exists(), "nothing appears before the swap"
        folder.commit()
    assert sorted(p.name for p in final.iterdir()) == ["certificate.json", MANIFEST]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_an_exception_leaves_the_previous_folder_untouched(tmp_path) -> None:
    final = tmp_path / "out"
    _previous(final, certificate__json="previous")
    with pytest.raises(RuntimeError), OutputFolder(final) as folder:
        (folder.path / "certificate.json").write_text("half")
        raise RuntimeError("interrupted")
    assert (final / "certificate.json").read_text() == "previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_stale_staging_of_a_dead_process_is_cleaned_and_a_lone_backup_restored(tmp_path) -> None:
    final = tmp_path / "out"
    dead = tmp_path / ".staging-out-999999999"
    dead.mkdir()
    backup = tmp_path / ".previous-out"
    backup.mkdir()
    (backup / "certificate.json").write_text("previous")  # killed between the two renames
    write_manifest(backup, tree_files(backup))
    with OutputFolder(final) as folder:
        assert not dead.exists()
        assert (final / "certificate.json").read_text() == "previous"
        (folder.path / "certificate.json").write_text("new")
        folder.commit()
    assert (final / "certificate.json").read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    assert os.getpid() > 0


def test_a_folder_without_a_manifest_is_not_replaced(tmp_path) -> None:
    final = tmp_path / "out"
    final.mkdir()
    (final / "certificate.json").write_text("not ours")
    with pytest.raises(FolderRefused, match=r"certificate\.json"), OutputFolder(final):
        pass
    assert sorted(p.name for p in final.iterdir()) == ["certificate.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
