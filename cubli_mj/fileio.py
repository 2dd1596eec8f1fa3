"""Writing output files so that nothing is lost and nothing misleads.

* :func:`atomic_path`: one file written under a hidden temporary name and renamed into place; what a killed
  writer left of a file, the next write of that file removes.
* :class:`OutputFolder`: one run's output folder. One process at a time (a lock file, ``.cubli-mj.lock``, held
  for the whole run; a second process is refused with the folder and the holder's pid and command); every file
  is staged in a hidden folder inside it and the set is swapped in only once complete, ``summary.json`` last; a
  manifest (``.cubli-mj-manifest.json``) lists the files this project wrote there, and only those are ever
  replaced or removed (a ``summary.json`` of someone else's is never trusted to say what to delete). Whatever a
  killed run (``kill -9``) left behind, staging folders and ``.partial`` files, the next run on the folder
  removes under the lock.
* :func:`show` and :func:`shell_quote`: a path in a one-line message, and in a command to paste into a shell.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import secrets
import shlex
import shutil
import sys
from pathlib import Path
from typing import Sequence

from cubli_mj import interrupts

try:
    import fcntl
except ImportError:  # Windows
    fcntl = None

LOCK_NAME = ".cubli-mj.lock"
OWNER_NAME = ".cubli-mj.owner"
MANIFEST_NAME = ".cubli-mj-manifest.json"
STAGING_PREFIX = ".cubli-mj-staging-"
#: the hidden temporary files of :func:`atomic_path`
_PARTIAL = re.compile(r"^\..+\.[0-9a-f]{8}\.partial$")


class OutputError(Exception):
    """An output folder that cannot be used (not writable, not a directory, taken by another process): a
    one-line message naming the path. The command line exits 2 on it, like bad input."""


def show(path) -> str:
    """``path`` for a one-line message: quoted, with any newline or control character escaped."""
    return repr(os.fspath(path))


def one_line(text: str) -> str:
    """``text`` with every newline and other control character escaped (``\\n``), so that a message that quotes
    a value (a path with a newline, say) stays on one line."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def shell_quote(path) -> str:
    """``path`` as one shell word that is safe to paste: shlex quoting, or bash's ``$'...'`` when it holds a
    newline or another control character (which shlex would leave raw)."""
    text = os.fspath(path)
    if text.isprintable():
        return shlex.quote(text)
    escaped = "".join(c if c.isprintable() and c not in "\\'" else
                      ("\\" + c if c in "\\'" else f"\\x{ord(c):02x}" if ord(c) < 256 else f"\\u{ord(c):04x}")
                      for c in text)
    return f"$'{escaped}'"


@contextlib.contextmanager
def atomic_path(path: Path | str):
    """Yield a fresh hidden path next to ``path`` to write to; when the block succeeds, rename it onto
    ``path`` (atomic on one file system), otherwise delete it and leave ``path`` as it was.

    The temporary file is locked (``flock``) by its writer until it is renamed or deleted, and the lock goes
    with the writer's process: what a killed writer (``kill -9``) left of ``path``, the next ``atomic_path`` of
    ``path`` removes, while a live writer's file (another process writing ``path`` now) is left alone."""
    path = Path(path)
    _remove_orphans(path)
    tmp, fd = _claim(path)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
        if fd is not None:
            os.close(fd)  # the lock goes last: the file is renamed or deleted by now


def _claim(path: Path) -> tuple[Path, int | None]:
    """A new temporary file of ``path``, created and locked: its path and the descriptor holding the lock."""
    while True:
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.partial")
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        if fcntl is None:  # no flock (Windows, where an open file cannot be renamed): the name reserved only
            os.close(fd)
            return tmp, None
        fcntl.flock(fd, fcntl.LOCK_EX)
        if _same_file(tmp, fd):
            return tmp, fd
        os.close(fd)  # removed as an orphan between its creation and the lock: take another name


def _same_file(name: Path, fd: int) -> bool:
    try:
        here, held = os.stat(name), os.fstat(fd)
    except OSError:
        return False
    return (here.st_dev, here.st_ino) == (held.st_dev, held.st_ino)


def _remove_orphans(path: Path) -> None:
    """Remove the temporary files of ``path`` that no process holds locked: their writers were killed."""
    pattern = re.compile(rf"^\.{re.escape(path.name)}\.[0-9a-f]{{8}}\.partial$")
    try:
        names = [entry.name for entry in os.scandir(path.parent) if pattern.match(entry.name)]
    except OSError:
        return
    for name in names:
        _remove_if_orphaned(path.parent / name)


def _remove_if_orphaned(partial: Path) -> None:
    """Remove the temporary file ``partial`` unless its writer holds its lock (where there is no ``flock``,
    nothing tells a live writer's file from a killed one's: none is removed)."""
    if fcntl is None:
        return
    try:
        fd = os.open(partial, os.O_RDONLY)
    except OSError:
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # refused while its writer lives
        if _same_file(partial, fd):
            partial.unlink()
    except OSError:
        pass
    finally:
        os.close(fd)


def check_writable_folder(path: Path, option: str = "--out") -> None:
    """Raise :class:`OutputError` unless ``path`` is a writable directory or could be created as one (its
    nearest existing ancestor is a writable directory). Creates nothing."""
    path = Path(path)
    if os.fspath(path) == "":
        raise OutputError(f"{option} '': an empty path; give a directory (e.g. {option} runs/mine)")
    if path.exists():
        if not path.is_dir():
            raise OutputError(f"{option} {show(path)}: exists and is not a directory")
        if not os.access(path, os.W_OK | os.X_OK):
            raise OutputError(f"{option} {show(path)}: the directory is not writable")
        return
    ancestor = path.absolute().parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OutputError(f"{option} {show(path)}: cannot create the directory ({show(ancestor)} is not a directory)")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {show(path)}: cannot create the directory ({show(ancestor)} is not writable)")


def read_manifest(folder: Path) -> list[str]:
    """The plain file names this project's manifest in ``folder`` lists (empty if none or unreadable)."""
    try:
        names = json.loads((Path(folder) / MANIFEST_NAME).read_text()).get("files", [])
    except (OSError, ValueError, AttributeError):
        return []
    return [n for n in names if isinstance(n, str) and n and Path(n).name == n and not n.startswith(".")]


def _write_manifest(folder: Path, names: Sequence[str]) -> None:
    with atomic_path(folder / MANIFEST_NAME) as tmp:
        tmp.write_text(json.dumps({"written_by": "cubli-mj", "files": sorted(set(names))}, indent=1) + "\n")


def _command_line() -> str:
    return " ".join(shlex.quote(a) for a in [Path(sys.argv[0]).name, *sys.argv[1:]]) if sys.argv else "?"


class OutputFolder:
    """One run's output folder, used as a context manager (see the module docstring).

    >>> with OutputFolder(Path("runs/mine")) as out:          # doctest: +SKIP
    ...     out.stage("trajectory.npz").write_bytes(...)      # files go to out.stage(name)
    ...     out.commit(["trajectory.npz", "summary.json"])    # swapped in, summary.json last

    Entering checks the folder (:func:`check_writable_folder`), creates it, takes the lock (or raises
    :class:`OutputError` naming the folder and the process holding it), removes what killed runs left and makes
    the staging folder. Leaving removes the staging folder and releases the lock; a folder this object created
    and never committed into is removed again, so a failed or interrupted run leaves no empty folder.
    """

    def __init__(self, path: Path | str, option: str = "--out"):
        self.path = Path(path)
        self.option = option
        self.staging: Path | None = None
        self.committed = False
        self._created: list[Path] = []
        self._lock = None

    def __enter__(self) -> "OutputFolder":
        from filelock import FileLock, Timeout

        check_writable_folder(self.path, self.option)
        missing = []
        p = self.path.absolute()
        while not p.exists():
            missing.append(p)
            p = p.parent
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{self.option} {show(self.path)}: cannot create the directory "
                              f"({exc.strerror or exc})") from None
        self._created = missing  # deepest first
        try:
            lock = FileLock(str(self.path / LOCK_NAME), timeout=0)
            try:
                lock.acquire()
            except Timeout:
                raise OutputError(f"{self.option} {show(self.path)}: another cubli-mj process is writing there "
                                  f"({self._holder()}); wait for it to finish or choose another {self.option}") from None
            except OSError as exc:
                raise OutputError(f"{self.option} {show(self.path)}: cannot lock the directory "
                                  f"({exc.strerror or exc})") from None
            self._lock = lock
            (self.path / OWNER_NAME).write_text(f"pid {os.getpid()}: {_command_line()}\n")
            self._clean_leftovers()
            self.staging = self.path / f"{STAGING_PREFIX}{os.getpid()}-{secrets.token_hex(4)}"
            self.staging.mkdir()
        except BaseException:
            self._close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self._close()

    def _holder(self) -> str:
        try:
            text = (self.path / OWNER_NAME).read_text().strip()
        except OSError:
            return "its pid is unknown"
        return repr(text)[1:-1] if text else "its pid is unknown"

    def _clean_leftovers(self) -> None:
        """Staging folders and ``.partial`` files of runs that were killed (we hold the lock: no other run
        writes here now, and a single file's writer, which takes no folder lock, holds its file's own)."""
        for entry in self.path.iterdir():
            if entry.name.startswith(STAGING_PREFIX) and entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry, ignore_errors=True)
            elif _PARTIAL.match(entry.name) and entry.is_file():
                if fcntl is None:
                    entry.unlink(missing_ok=True)
                else:  # one a process without the folder's lock is writing (build -o DIR/FILE) stays
                    _remove_if_orphaned(entry)

    def stage(self, name: str) -> Path:
        """Where to write the output file ``name`` (a plain file name) before :meth:`commit`."""
        if self.staging is None:
            raise RuntimeError("OutputFolder.stage outside its with block")
        if Path(name).name != name or name.startswith("."):
            raise ValueError(f"output file name {name!r}: a plain, visible file name")
        return self.staging / name

    def commit(self, names: Sequence[str]) -> None:
        """Swap the staged files ``names`` into the folder as a set, ``summary.json`` (if among them) last:
        the previous run's ``summary.json`` goes first, then each new file is renamed into place, then the files
        of the previous runs that this run does not rewrite (those the manifest lists; nothing else) are
        removed, then the new ``summary.json`` is renamed in. A kill in the middle leaves no summary (nothing
        vouches for a mixed set) and a manifest listing both runs' files, which the next run cleans up. A signal
        that came before, its interrupt swallowed on the way (cubli_mj.interrupts), stops it here: nothing is
        swapped in."""
        interrupts.check()  # a signal that came before the swap, its interrupt swallowed: nothing is written
        with interrupts.held():  # the swap is never cut short by them
            self._swap(list(names))

    def _swap(self, names: list[str]) -> None:
        for name in names:
            if not self.stage(name).is_file():
                raise FileNotFoundError(f"{name} was not staged in {self.staging}")
        previous = read_manifest(self.path)
        _write_manifest(self.path, previous + names)
        (self.path / "summary.json").unlink(missing_ok=True)
        last = [n for n in names if n == "summary.json"]
        for name in [n for n in names if n != "summary.json"] + last:
            if name == "summary.json":
                for stale in set(previous) - set(names):
                    (self.path / stale).unlink(missing_ok=True)
            os.replace(self.stage(name), self.path / name)
        if not last:
            for stale in set(previous) - set(names):
                (self.path / stale).unlink(missing_ok=True)
        _write_manifest(self.path, names)
        self.committed = True

    def _close(self) -> None:
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None
        if self._lock is not None:
            forget = not self.committed and self._created
            with contextlib.suppress(OSError):
                (self.path / OWNER_NAME).unlink(missing_ok=True)
            if forget:  # a folder made for this run and left unused: remove it again (lock file included)
                with contextlib.suppress(OSError):
                    (self.path / LOCK_NAME).unlink(missing_ok=True)
            self._lock.release()
            self._lock = None
        if not self.committed:
            for folder in self._created:  # deepest first; only those still empty
                with contextlib.suppress(OSError):
                    folder.rmdir()
        self._created = []
