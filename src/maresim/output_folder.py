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

A folder has a kind (:meth:`OutputFolder.claim`: ``run``, ``sweep``), recorded in the lock file before
anything of that kind is written there; a writer of another kind is refused. A subfolder is cleared by
moving it aside (:meth:`OutputFolder.discard`, one rename) before it is removed, so that a folder never
holds half of an old subfolder beside new files. :func:`write_recorded` writes a file and returns its
record (name, size, SHA-256, hashed as it is written), and :func:`check_recorded` checks a folder's
files against such records (missing, extra, resized or changed files).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import os
import secrets
import shutil
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path
from typing import BinaryIO

from .errors import InputError, MaresimError

#: The lock file inside an output folder (kept: removing it would race with a process locking it); it
#: holds the folder's kind (OutputFolder.claim).
LOCK_NAME = ".maresim.lock"
#: Temporary files are ``TEMP_PREFIX + random hex + TEMP_SUFFIX``, whatever the final name's length.
TEMP_PREFIX = ".maresim-"
TEMP_SUFFIX = ".tmp"
#: The longest file name most file systems (and Linux's NAME_MAX) accept, in bytes.
NAME_MAX = 255
#: The longest kind a lock file records (OutputFolder.claim), in bytes.
KIND_MAX = 32
#: The keys of a file's record (write_recorded, check_recorded).
RECORD_NAME, RECORD_BYTES, RECORD_SHA256 = "name", "bytes", "sha256"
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

    def claim(self, kind: str) -> None:
        """Record that this folder holds a ``kind`` (``run``, ``sweep``), or refuse it (InputError) when it
        holds another kind; call it before writing anything of that kind."""
        if self._lock is None:
            raise RuntimeError("claim() needs the folder entered (locked)")
        recorded = folder_kind(self.path)
        if recorded is not None and recorded != kind:
            raise InputError([f"holds a {recorded} (its {LOCK_NAME} records it): a {kind} is never written into "
                              f"a {recorded}'s folder; choose another folder"], source=_where(self.path))
        if recorded is None:
            try:
                os.pwrite(self._lock, kind.encode("ascii") + b"\n", 0)
            except OSError as exc:
                raise WriteError(self.file(LOCK_NAME), _reason(exc), exc.errno) from None

    def discard(self, name: str) -> None:
        """Remove the file, symlink or folder ``name`` (never what a symlink points to): a folder is first
        renamed aside under a temporary name (one atomic step), then removed, so that a process killed
        meanwhile leaves no part of it under ``name`` (the next writer removes what is left aside)."""
        path = self.file(name)
        if not path.is_dir() or path.is_symlink():
            self.remove((name,))
            return
        aside = path.with_name(f"{TEMP_PREFIX}{secrets.token_hex(8)}{TEMP_SUFFIX}")
        try:
            os.rename(path, aside)
        except FileNotFoundError:
            return
        except OSError as exc:
            raise WriteError(path, f"could not remove the previous folder: {_reason(exc)}", exc.errno) from None
        _discard(aside)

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
    """Remove a temporary file, or a folder moved aside (discard): never following a symlink."""
    with contextlib.suppress(OSError):
        if temporary.is_dir() and not temporary.is_symlink():
            shutil.rmtree(temporary)
        else:
            os.unlink(temporary)


def folder_kind(folder: str | os.PathLike) -> str | None:
    """The kind recorded in ``folder``'s lock file (OutputFolder.claim), None when there is none."""
    try:
        with open(Path(folder) / LOCK_NAME, "rb") as file:
            return file.read(KIND_MAX).decode("ascii").strip() or None
    except (OSError, UnicodeDecodeError):
        return None


def refuse_replacing_inputs(folder: "OutputFolder", names: Iterable[str],
                            inputs: Mapping[str, str | os.PathLike | None], doer: str = "run") -> None:
    """InputError when a file ``folder`` is about to write (``names``) is one of the inputs (``inputs``: role ->
    path) that the ``doer`` reads, by identity (``--out`` the input's own folder, a symlink or a hard link)."""
    for role, path in inputs.items():
        for name in names:
            if path is not None and same_file(path, folder.file(name)):
                raise InputError([f"its {name} is the {role} file this {doer} reads ({path}): a {doer} never "
                                  f"replaces its own input; choose another output folder, or use a copy of the "
                                  f"file"], source=f"output folder {folder.path}")


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """Whether ``a`` and ``b`` are the same file or folder (device and inode), by whatever path
    (a symlink, a bind mount, ``..``); False when either does not exist."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


class _Hashing:
    """A binary file that counts and hashes (SHA-256) what is written through it."""

    def __init__(self, file: BinaryIO) -> None:
        self.file = file
        self.digest = hashlib.sha256()
        self.size = 0
        self.closed = False

    def write(self, data) -> int:
        self.digest.update(data)
        self.size += len(data)
        return self.file.write(data)

    def flush(self) -> None:
        self.file.flush()

    def tell(self) -> int:
        return self.size

    def writable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return False

    def close(self) -> None:  # the file is closed by write_atomic
        self.closed = True


def write_recorded(path: str | os.PathLike, write: Callable[[BinaryIO], object]) -> dict:
    """:func:`write_atomic`, returning the file's record: its name, size in bytes and SHA-256, hashed as it
    is written (no second read)."""
    hashing: list[_Hashing] = []

    def through(file: BinaryIO) -> None:
        hashing.append(_Hashing(file))
        write(hashing[0])

    path = write_atomic(path, through)
    return {RECORD_NAME: path.name, RECORD_BYTES: hashing[0].size, RECORD_SHA256: hashing[0].digest.hexdigest()}


def file_sha256(path: str | os.PathLike) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as file:
        while block := file.read(1 << 20):
            digest.update(block)
    return digest.hexdigest()


def check_recorded(folder: str | os.PathLike, records: Iterable[dict], *, hashes: bool = True) -> list[str]:
    """What differs between the files of ``folder`` (its hidden ones aside) and ``records`` (write_recorded's),
    one line each: a file missing, one not recorded (an extra or foreign file), one of another size, or
    (with ``hashes``) of another SHA-256. Empty: the folder holds exactly the recorded files."""
    folder = Path(folder)
    records = {record[RECORD_NAME]: record for record in records}
    try:
        present = {entry.name: entry for entry in os.scandir(folder) if not entry.name.startswith(".")}
    except OSError as exc:
        return [f"{os.fspath(folder)} cannot be listed: {_reason(exc)}"]
    problems = [f"{name} is missing" for name in records if name not in present]
    problems += [f"{name} is not one of the recorded files (an extra or foreign file)"
                 for name in sorted(present) if name not in records]
    for name, record in records.items():
        if name not in present:
            continue
        try:
            size = present[name].stat(follow_symlinks=False).st_size
            if present[name].is_symlink() or not present[name].is_file(follow_symlinks=False):
                problems.append(f"{name} is not a plain file")
            elif size != record[RECORD_BYTES]:
                problems.append(f"{name} is {size} bytes long, recorded as {record[RECORD_BYTES]}")
            elif hashes and file_sha256(folder / name) != record[RECORD_SHA256]:
                problems.append(f"{name} has changed since it was written (its SHA-256 differs from the record)")
        except OSError as exc:
            problems.append(f"{name} cannot be read: {_reason(exc)}")
    return problems


def remove_leftovers(folder: Path) -> None:
    """Remove the temporary files (and folders moved aside) a killed process left in ``folder`` (call it
    holding the lock)."""
    with contextlib.suppress(OSError):
        for leftover in folder.glob(f"{TEMP_PREFIX}*{TEMP_SUFFIX}"):
            _discard(leftover)


__all__ = ["KIND_MAX", "LOCK_NAME", "NAME_MAX", "OutputFolder", "WriteError", "check_folder_name",
           "check_not_root_or_home", "check_recorded", "file_sha256", "folder_kind", "refuse_replacing_inputs", "remove_leftovers", "same_file",
           "using", "write_atomic", "write_recorded"]
