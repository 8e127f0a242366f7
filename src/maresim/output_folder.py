"""The folder a command writes into: checked, locked, and written atomically.

``with OutputFolder(path) as folder:`` refuses a path that cannot be a folder (a file, a path under a
file, a name component over 255 bytes or holding a NUL byte, a folder that cannot be created or
written) with a one-line :class:`~maresim.errors.InputError`; creates the folder; and holds an
exclusive ``flock`` on ``.maresim.lock`` inside it until the block ends, so that a second maresim
process writing the same folder is refused instead of interleaving its files.

Every file goes through :func:`write_atomic`: written to a fresh temporary file in the same folder
(``O_EXCL | O_NOFOLLOW``), then renamed onto its name, so a reader sees the old file or the whole new
one, never half of one, and a symlink planted at the name is replaced rather than followed. A write
that fails (disk full, I/O error) raises :class:`WriteError` naming the file and the reason, and
leaves no temporary file behind.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import secrets
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import BinaryIO

from .errors import InputError, MaresimError

#: The lock file inside an output folder (kept: removing it would race with a process locking it).
LOCK_NAME = ".maresim.lock"
#: Temporary files are ``TEMP_PREFIX + random hex + TEMP_SUFFIX``, whatever the final name's length.
TEMP_PREFIX = ".maresim-"
TEMP_SUFFIX = ".tmp"
#: The longest file name most file systems (and Linux's NAME_MAX) accept, in bytes.
NAME_MAX = 255
_TEMP_FLAGS = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC


class WriteError(MaresimError):
    """Writing a file failed (disk full, I/O error...): ``path``, the OS's ``reason`` and its ``errno``."""

    def __init__(self, path: Path, reason: str, code: int | None = None) -> None:
        self.path = Path(path)
        self.reason = reason
        self.errno = code
        super().__init__(f"could not write {os.fspath(path)}: {reason}")


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc)


def _where(path: Path) -> str:
    """The folder as named in messages, shortened when absurdly long."""
    text = os.fspath(path)
    return "output folder " + (text if len(text) <= 120 else text[:100] + "...")


def check_folder_name(path: Path) -> None:
    """Refuse a path with a NUL byte or a component longer than ``NAME_MAX`` bytes (InputError)."""
    text = os.fspath(path)
    if "\0" in text:
        raise InputError(["holds a NUL byte: a file name cannot"], source=_where(Path(text.replace("\0", "\\0"))))
    for part in Path(text).parts:
        size = len(os.fsencode(part))
        if size > NAME_MAX:
            raise InputError([f"the name {part[:40]!r}... is {size} bytes long: at most {NAME_MAX} bytes"],
                             source=_where(path))


def check_not_root_or_home(path: Path) -> None:
    """Refuse (InputError) a file system's root and the home folder: a run writes its files (and removes a
    previous run's) straight into its output folder, so it takes a folder of its own."""
    where = Path(os.path.abspath(path))
    with contextlib.suppress(OSError, RuntimeError):  # a path that cannot be resolved is checked as written
        where = where.resolve()
    if where == Path(where.anchor):
        raise InputError([f"is the file system's root ({where}): maresim writes a run's files (and removes a "
                          f"previous run's) straight into its output folder; give it a folder of its own, "
                          f"e.g. runs/NAME"], source=_where(path))
    with contextlib.suppress(OSError, RuntimeError, KeyError):  # no home folder known: nothing to compare
        if where == Path.home().resolve():
            raise InputError([f"is the home folder ({where}): maresim writes a run's files (and removes a "
                              f"previous run's) straight into its output folder; give it a folder of its own, "
                              f"e.g. runs/NAME"], source=_where(path))


def _file_above(path: Path) -> Path | None:
    """The nearest existing ancestor of ``path`` that is not a folder, if any."""
    for parent in path.parents:
        if parent.exists() or parent.is_symlink():
            return None if parent.is_dir() else parent
    return None


def _create(path: Path) -> None:
    if path.exists() and not path.is_dir():
        raise InputError(["is a file, not a folder"], source=_where(path))
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        blocker = _file_above(path)
        if blocker is not None:
            raise InputError([f"lies under {os.fspath(blocker)}, which is a file, not a folder"],
                             source=_where(path)) from None
        raise InputError([f"cannot be created: {_reason(exc)}"], source=_where(path)) from None


class OutputFolder:
    """A checked, created and locked output folder; use it as a context manager."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self._lock: int | None = None

    def __enter__(self) -> OutputFolder:
        check_folder_name(self.path)
        check_not_root_or_home(self.path)
        _create(self.path)
        lock = self.path / LOCK_NAME
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o666)
        except OSError as exc:
            raise InputError([f"cannot be written: {_reason(exc)} (creating {os.fspath(lock)})"],
                             source=_where(self.path)) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise InputError(["is being written by another maresim process"],
                                 source=os.fspath(self.path)) from None
            raise InputError([f"cannot be locked: {_reason(exc)}"],
                             source=_where(self.path)) from None
        self._lock = fd
        remove_leftovers(self.path)
        return self

    def __exit__(self, *exc_info) -> None:
        if self._lock is not None:
            os.close(self._lock)  # closing the descriptor releases the flock
            self._lock = None

    @property
    def locked(self) -> bool:
        return self._lock is not None

    def file(self, name: str) -> Path:
        """The path of ``name`` in the folder; ``name`` must be a plain file name."""
        if not name or name in (".", "..") or "/" in name or "\0" in name:
            raise ValueError(f"{name!r} is not a plain file name")
        return self.path / name

    def write(self, name: str, write: Callable[[BinaryIO], object]) -> Path:
        """Write the file ``name`` atomically: ``write`` gets a binary file open for writing."""
        return write_atomic(self.file(name), write)

    def write_bytes(self, name: str, data: bytes) -> Path:
        return self.write(name, lambda file: file.write(data))

    def write_text(self, name: str, text: str) -> Path:
        return self.write_bytes(name, text.encode("utf-8"))

    def remove(self, names: Iterable[str]) -> None:
        """Remove the files (or symlinks, never their targets) of ``names`` that exist; folders are left."""
        for name in names:
            path = self.file(name)
            try:
                if path.is_symlink() or path.is_file():
                    path.unlink()
            except FileNotFoundError:
                pass
            except OSError as exc:
                raise WriteError(path, f"could not remove the previous file: {_reason(exc)}", exc.errno) from None

    def subfolder(self, name: str) -> Path:
        """The folder ``name`` inside this one, created if missing; a symlink or a file there is refused."""
        path = self.file(name)
        try:
            path.mkdir(exist_ok=True)
        except OSError as exc:
            raise WriteError(path, _reason(exc), exc.errno) from None
        if path.is_symlink() or not path.is_dir():
            raise InputError([f"{name} is not a folder (a symlink or a file): maresim writes only inside"],
                             source=_where(self.path))
        remove_leftovers(path)
        return path


@contextlib.contextmanager
def using(out: OutputFolder | str | os.PathLike) -> Iterator[OutputFolder]:
    """``out`` itself when it is an entered OutputFolder, else a new one held for the block.

    Library functions take either, so a caller that already holds a folder's lock (the CLI) is not
    refused by its own lock.
    """
    if isinstance(out, OutputFolder) and out.locked:
        yield out
        return
    with OutputFolder(out.path if isinstance(out, OutputFolder) else out) as folder:
        yield folder


def write_atomic(path: str | os.PathLike, write: Callable[[BinaryIO], object]) -> Path:
    """Write ``path`` through a temporary file beside it, then rename it onto ``path``.

    ``write`` receives the temporary file (binary, open for writing). A symlink at ``path`` is
    replaced, never followed. An OSError while writing raises :class:`WriteError`; the temporary
    file is removed whatever fails.
    """
    path = Path(path)
    temporary, fd = _new_temporary(path)
    try:
        with os.fdopen(fd, "wb") as file:
            write(file)
        os.replace(temporary, path)
    except OSError as exc:
        _discard(temporary)
        raise WriteError(path, _reason(exc), exc.errno) from None
    except BaseException:
        _discard(temporary)
        raise
    return path


def _new_temporary(path: Path) -> tuple[Path, int]:
    for _ in range(100):
        temporary = path.with_name(f"{TEMP_PREFIX}{secrets.token_hex(8)}{TEMP_SUFFIX}")
        try:
            return temporary, os.open(temporary, _TEMP_FLAGS, 0o666)
        except FileExistsError:
            continue
        except OSError as exc:
            raise WriteError(path, _reason(exc), exc.errno) from None
    raise WriteError(path, "no free temporary name beside it")


def _discard(temporary: Path) -> None:
    with contextlib.suppress(OSError):
        os.unlink(temporary)


def remove_leftovers(folder: Path) -> None:
    """Remove the temporary files a killed process left in ``folder`` (call it holding the lock)."""
    with contextlib.suppress(OSError):
        for leftover in folder.glob(f"{TEMP_PREFIX}*{TEMP_SUFFIX}"):
            _discard(leftover)


__all__ = ["LOCK_NAME", "NAME_MAX", "OutputFolder", "WriteError", "check_folder_name", "check_not_root_or_home",
           "remove_leftovers", "using", "write_atomic"]
