"""Crash-safe, owned output folders: built in a staging folder, swapped in whole.

A failed or interrupted run leaves the previous folder exactly as it was, and old and new
files never mix. Staging and backup folders left by a killed process are removed by the
next run (and a lone backup, left between the two renames of a swap, is restored).

**Ownership.** Every folder romsynth commits carries a manifest, ``romsynth-manifest.json``
(:data:`MANIFEST`): every file romsynth wrote in that folder tree, as relative POSIX path ->
SHA-256, with a format version and the romsynth version. romsynth replaces a folder, or
writes into one (``emit``'s ``code/``, ``simulate``'s ``data/``, ``report``'s files), only
when it is new, empty, or *owned*: its files are exactly those of its manifest, each with
its recorded SHA-256 (directories are implied by the files; ``__pycache__`` folders and
romsynth's own staging, backup and temporary entries are ignored). Any other folder is
refused (:class:`FolderRefused`, exit 2) with a sentence naming the foreign, changed or
missing files. Ownership is checked when the folder is entered and again just before the
swap (:meth:`OutputFolder.commit`), so a file dropped in during a long run is not deleted.
A sub-folder written into an owned folder (``OutputFolder(DIR / "code", root=DIR)``)
updates ``DIR``'s manifest when it commits, so the manifest stays true.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

from romsynth.core.errors import EXIT_BAD_INPUT, RomsynthError

__all__ = [
    "MANIFEST",
    "FolderRefused",
    "Ownership",
    "OutputFolder",
    "check_owned",
    "check_writable",
    "ownership",
    "read_manifest",
    "tree_files",
    "refuse_holding",
    "update_manifest",
    "write_manifest",
]

_STAGING = ".staging-"
_BACKUP = ".previous-"

#: The manifest's name, at the top of every folder romsynth commits.
MANIFEST = "romsynth-manifest.json"
#: The manifest's format (``"format"``) and its version (``"format_version"``).
MANIFEST_FORMAT = "romsynth-manifest"
MANIFEST_VERSION = 1
_IGNORED_DIR = "__pycache__"
#: romsynth's own transient entries at the top of a folder (staging and backup folders of
#: a sub-folder swap, temporary files of an atomic replace): never the user's.
_TRANSIENT = re.compile(
    r"\.staging-(code|data|figures)-\d+|\.previous-(code|data|figures)"
    r"|\.(report\.html|report\.md|romsynth-manifest\.json)\.tmp-\d+"
)
_NAMED = 5  # how many file names a refusal sentence names


class FolderRefused(RomsynthError):
    """An output folder romsynth will not replace or write into (exit 2, bad input)."""

    exit_code = EXIT_BAD_INPUT


# ----------------------------------------------------------------------------- the manifest
def _sha256(path: Path) -> str:
    sha = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 16), b""):
            sha.update(block)
    return sha.hexdigest()


def _walk(root: Path, errors: list[str]) -> dict[str, Path]:
    """Relative POSIX path -> path of every non-directory entry under ``root`` that a
    manifest accounts for: the manifest itself, ``__pycache__`` folders and romsynth's
    transient top-level entries left out. Symbolic links are listed, never followed."""
    found: dict[str, Path] = {}

    def failed(exc: OSError) -> None:
        errors.append(f"{exc.filename}: {exc.strerror or exc}")

    for dirpath, dirnames, filenames in os.walk(root, onerror=failed):
        here = Path(dirpath)
        rel_dir = here.relative_to(root)
        top = rel_dir.parts == ()
        keep = []
        for name in dirnames:
            if name == _IGNORED_DIR and not (here / name).is_symlink():
                continue
            if top and _TRANSIENT.fullmatch(name) and not (here / name).is_symlink():
                continue
            if (here / name).is_symlink():  # a link to a folder: an entry, not descended
                found[(rel_dir / name).as_posix()] = here / name
                continue
            keep.append(name)
        dirnames[:] = keep
        for name in filenames:
            if top and (name == MANIFEST or _TRANSIENT.fullmatch(name)):
                continue
            found[(rel_dir / name).as_posix()] = here / name
    return found


def tree_files(root: str | Path) -> dict[str, str]:
    """Relative POSIX path -> SHA-256 of every file under ``root`` (what a manifest of
    ``root`` records: the manifest, ``__pycache__`` and transient entries left out)."""
    root = Path(root)
    errors: list[str] = []
    out = {}
    for rel, path in sorted(_walk(root, errors).items()):
        if path.is_symlink() or not path.is_file():
            raise OSError(f"{path}: not a regular file")
        out[rel] = _sha256(path)
    if errors:
        raise OSError("; ".join(errors))
    return out


def read_manifest(root: str | Path) -> dict[str, str] | None:
    """The files of ``root/romsynth-manifest.json`` (path -> SHA-256), or None when there
    is none. Raises ValueError for a manifest that cannot be read or is malformed."""
    path = Path(root) / MANIFEST
    if not os.path.lexists(path):
        return None
    if path.is_symlink() or not path.is_file():
        raise ValueError(f"{MANIFEST} is not a regular file")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ValueError(f"{MANIFEST} cannot be read ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT:
        raise ValueError(f"{MANIFEST} is not a romsynth manifest")
    if data.get("format_version") != MANIFEST_VERSION:
        raise ValueError(
            f"{MANIFEST} has format version {data.get('format_version')!r}, this romsynth "
            f"reads {MANIFEST_VERSION}"
        )
    files = data.get("files")
    if not isinstance(files, dict):
        raise ValueError(f"{MANIFEST} lists no files")
    for rel, sha in files.items():
        parts = rel.split("/") if isinstance(rel, str) else [""]
        if (
            not isinstance(rel, str)
            or rel.startswith("/")
            or "\\" in rel
            or any(p in ("", ".", "..") for p in parts)
            or not isinstance(sha, str)
            or not re.fullmatch(r"[0-9a-f]{64}", sha)
        ):
            raise ValueError(f"{MANIFEST} has a malformed entry {rel!r}")
    return dict(files)


def write_manifest(root: str | Path, files: dict[str, str]) -> Path:
    """Write ``root/romsynth-manifest.json`` listing ``files`` (atomically, synced)."""
    from romsynth import __version__

    root = Path(root)
    data = {
        "format": MANIFEST_FORMAT,
        "format_version": MANIFEST_VERSION,
        "romsynth_version": __version__,
        "files": dict(sorted(files.items())),
    }
    path = root / MANIFEST
    staging = root / f".{MANIFEST}.tmp-{os.getpid()}"
    with open(staging, "w", encoding="utf-8") as handle:
        handle.write(json.dumps(data, indent=2) + "\n")
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(staging, path)
    _sync_dir(root)
    return path


def update_manifest(root: str | Path, replaced: list[str], files: dict[str, str]) -> Path:
    """Rewrite ``root``'s manifest: the entries at or under each path of ``replaced`` are
    dropped, ``files`` (paths relative to ``root``) are added; the others stay."""
    root = Path(root)
    listed = read_manifest(root) or {}
    kept = {
        rel: sha
        for rel, sha in listed.items()
        if not any(rel == r or rel.startswith(r.rstrip("/") + "/") for r in replaced)
    }
    kept.update(files)
    return write_manifest(root, kept)


# ------------------------------------------------------------------------------ ownership
@dataclass(frozen=True)
class Ownership:
    """Is a folder romsynth's to replace? (:func:`ownership`)

    Attributes
    ----------
    exists
        The path exists.
    foreign
        Files the manifest does not list (every file when there is no manifest).
    changed
        Listed files whose SHA-256 differs (or that are no longer regular files).
    missing
        Listed files that are gone.
    reason
        Anything else that makes the folder unusable (not a folder, an unreadable
        manifest or sub-folder); empty when none.
    manifest
        The folder has a readable manifest.
    """

    exists: bool
    foreign: tuple[str, ...] = ()
    changed: tuple[str, ...] = ()
    missing: tuple[str, ...] = ()
    reason: str = ""
    manifest: bool = False

    @property
    def owned(self) -> bool:
        """New, empty, or exactly its manifest: romsynth may replace or write into it."""
        return not (self.foreign or self.changed or self.missing or self.reason)

    def sentence(self, label: str, action: str = "replace") -> str:
        """One sentence naming the first few foreign, changed or missing files."""
        if self.reason:
            return f"{label}: {self.reason}; refusing to {action} it."
        parts = []
        if self.foreign:
            tail = "" if self.manifest else f"; there is no {MANIFEST}"
            parts.append(f"files romsynth did not write ({_names(self.foreign)}{tail})")
        if self.changed:
            parts.append(f"files changed since romsynth wrote them ({_names(self.changed)})")
        text = "holds " + " and ".join(parts) if parts else ""
        if self.missing:
            text += (" and " if text else "") + (
                f"lacks files romsynth wrote ({_names(self.missing)})"
            )
        if self.foreign and (self.changed or self.missing):
            remedy = "remove or restore them"
        elif self.foreign:
            remedy = "remove them"
        else:
            remedy = "restore them"
        return (
            f"{label}: {text}; refusing to {action} it. Choose a new or empty folder, or {remedy}."
        )


def _names(names: tuple[str, ...]) -> str:
    shown = ", ".join(names[:_NAMED])
    return shown + (f" and {len(names) - _NAMED} more" if len(names) > _NAMED else "")


def ownership(root: str | Path) -> Ownership:
    """Compare a folder with its manifest (module docstring). Never raises."""
    root = Path(root)
    if not os.path.lexists(root):
        return Ownership(False)
    if not root.is_dir():
        return Ownership(True, reason="exists and is not a folder")
    try:
        listed = read_manifest(root)
    except ValueError as exc:
        return Ownership(True, reason=f"its {exc}")
    errors: list[str] = []
    on_disk = _walk(root, errors)
    if errors:
        return Ownership(True, reason=f"cannot be read ({'; '.join(errors[:_NAMED])})")
    if listed is None:
        return Ownership(True, foreign=tuple(sorted(on_disk)))
    foreign = tuple(sorted(set(on_disk) - set(listed)))
    missing = tuple(sorted(set(listed) - set(on_disk)))
    changed = []
    for rel in sorted(set(listed) & set(on_disk)):
        path = on_disk[rel]
        try:
            same = not path.is_symlink() and path.is_file() and _sha256(path) == listed[rel]
        except OSError:
            same = False
        if not same:
            changed.append(rel)
    return Ownership(True, foreign, tuple(changed), missing, manifest=True)


def check_owned(root: str | Path, label: str | None = None, action: str = "replace") -> None:
    """Raise :class:`FolderRefused` (exit 2) unless ``root`` is new, empty or owned."""
    state = ownership(root)
    if not state.owned:
        raise FolderRefused(state.sentence(label or str(root), action))


def refuse_holding(folder: str | Path, file: str | Path, label: str | None = None) -> None:
    """Raise :class:`FolderRefused` when ``file`` (by resolved or absolute path) lies inside
    the folder tree ``folder``: replacing the folder would delete it."""
    folder = Path(folder)
    for f, d in (
        (Path(file).resolve(), folder.resolve()),
        (Path(os.path.abspath(file)), Path(os.path.abspath(folder))),
    ):
        if d == f or d in f.parents:
            raise FolderRefused(
                f"{label or folder}: holds the problem file {file}; refusing to replace a "
                "folder that contains its own input. Choose a folder outside it."
            )


def check_writable(target: str | Path, label: str | None = None) -> None:
    """Raise :class:`FolderRefused` (exit 2) unless ``target`` can be swapped in: its
    parent (or, when that does not exist yet, the nearest existing ancestor, where it
    will be created) and ``target`` itself, when it exists, must be writable folders.
    Checked with ``os.access`` and, in an existing parent, by creating and removing the
    staging folder; meant to run before any long computation."""
    target = Path(os.path.abspath(target))
    label = label or str(target)
    place = target.parent
    while not os.path.lexists(place) and place != place.parent:
        place = place.parent
    if not place.is_dir():
        raise FolderRefused(f"{label}: cannot be created: {place} is not a folder.")
    places = [place] + ([target] if target.is_dir() else [])
    for p in places:
        if not os.access(p, os.W_OK | os.X_OK):
            raise FolderRefused(
                f"{label}: cannot write in {p} (permission denied); nothing was computed or "
                "written. Choose a folder you can write to."
            )
    if place == target.parent:
        probe = place / f"{_STAGING}{target.name}-{os.getpid()}"
        if os.path.lexists(probe):
            return  # our own staging folder (an OutputFolder already entered)
        try:
            probe.mkdir()
            probe.rmdir()
        except OSError as exc:
            raise FolderRefused(
                f"{label}: cannot write in {place} ({exc.strerror or exc}); nothing was "
                "computed or written. Choose a folder you can write to."
            ) from None


# ------------------------------------------------------------------------- the output folder
class OutputFolder:
    """Context manager: write into :attr:`path`, then :meth:`commit` swaps it in.

    Leaving the context without :meth:`commit` (an exception, a negative answer that
    should not replace the previous output) discards the staging folder.

    Parameters
    ----------
    final
        The folder to replace.
    root
        The owned folder whose manifest records ``final``'s files: ``final`` itself
        (default; its manifest is written into the staging folder) or a folder above it
        (``emit``'s ``DIR/code`` in ``DIR``: ``DIR``'s manifest is updated on commit).
    owned
        False: no ownership check and no manifest (a sub-folder built inside a staging
        folder, which its own commit records).
    label
        How refusal sentences name the folder (default its path), e.g. ``--out DIR``.
    """

    def __init__(
        self,
        final: str | Path,
        *,
        root: str | Path | None = None,
        owned: bool = True,
        label: str | None = None,
    ) -> None:
        self.final = Path(final).resolve()
        self.parent = self.final.parent
        self.root = self.final if root is None else Path(root).resolve()
        if self.root != self.final and self.root not in self.final.parents:
            raise ValueError(f"{self.final} is not inside {self.root}")
        self.owned = owned
        self.label = label or str(root if root is not None else final)
        self.path = self.parent / f"{_STAGING}{self.final.name}-{os.getpid()}"
        self.committed = False

    def _action(self) -> str:
        return "replace" if self.root == self.final else "write into"

    def __enter__(self) -> OutputFolder:
        self.parent.mkdir(parents=True, exist_ok=True)
        self._recover()
        if self.owned:
            check_owned(self.root, self.label, self._action())
        if self.path.exists():
            shutil.rmtree(self.path)
        self.path.mkdir()
        return self

    def commit(self) -> None:
        """Swap the staging folder in place of the final folder.

        Ownership is checked again first: when the folder was changed during the run (a
        file dropped in, a file edited), :class:`FolderRefused` is raised and both folders
        are left as they are (the staging folder is removed on leaving the context)."""
        staged: dict[str, str] = {}
        if self.owned:
            staged = tree_files(self.path)
            if self.root == self.final:
                write_manifest(self.path, staged)
        _sync_tree(self.path)
        if self.owned:
            check_owned(self.root, self.label, self._action())
        backup = self.parent / f"{_BACKUP}{self.final.name}"
        if backup.exists():
            shutil.rmtree(backup)
        if self.final.exists():
            os.rename(self.final, backup)
        os.rename(self.path, self.final)
        _sync_dir(self.parent)
        if backup.exists():
            shutil.rmtree(backup)
        if self.owned and self.root != self.final:
            rel = self.final.relative_to(self.root).as_posix()
            update_manifest(self.root, [rel], {f"{rel}/{k}": v for k, v in staged.items()})
        self.committed = True

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if not self.committed and self.path.exists():
            shutil.rmtree(self.path, ignore_errors=True)

    def _recover(self) -> None:
        prefix = f"{_STAGING}{self.final.name}-"
        for stale in self.parent.glob(prefix + "*"):
            pid = stale.name[len(prefix) :]
            if not pid.isdigit() or not _alive(int(pid)):
                shutil.rmtree(stale, ignore_errors=True)
        backup = self.parent / f"{_BACKUP}{self.final.name}"
        if backup.exists():
            if self.final.exists():
                shutil.rmtree(backup, ignore_errors=True)
            else:
                os.rename(backup, self.final)


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _sync_tree(root: Path) -> None:
    for path in root.rglob("*"):
        if path.is_file():
            with open(path, "rb") as handle:
                os.fsync(handle.fileno())
    _sync_dir(root)


def _sync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
