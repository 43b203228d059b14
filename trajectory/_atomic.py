"""Atomic file writes: a reader sees the old file or the new one, never a partial file.

The new content goes to a temporary file in the destination's directory (same file system),
is flushed and ``fsync``-ed, then ``os.replace`` puts it in place in one step and the
directory is ``fsync``-ed so the rename survives a power cut. If anything fails before the
rename, the temporary file is removed and the destination is untouched.

A symlink is followed: the file it points to is replaced and the link stays. A destination
that exists and is neither a regular file nor a directory (a device such as ``/dev/null`` or
``/dev/stdout``, a FIFO, a socket) is not replaced: it is opened and written in place, as
there is no file to swap in.

Examples
--------
>>> import pathlib, tempfile
>>> with tempfile.TemporaryDirectory() as d:
...     path = pathlib.Path(d) / "out.txt"
...     atomic_write_text(path, "hello\\n")
...     print(path.read_text(), end="")
...     print(sorted(p.name for p in pathlib.Path(d).iterdir()))
hello
['out.txt']
"""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from trajectory.errors import InvalidInput

__all__ = [
    "atomic_open",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_directory",
    "check_writable",
]


def _is_special(path: Path) -> bool:
    """True when *path* exists (following symlinks) and is no regular file or directory."""
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):
        return False
    return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode))


def _resolved(path: Path) -> Path:
    """The file a symlink points to (so it is replaced and the link kept), else *path*."""
    return Path(os.path.realpath(path)) if path.is_symlink() else path


def check_writable(target: str | os.PathLike[str]) -> Path:
    """Raise the ``OSError`` that writing *target* would meet, before any work is done.

    Parameters
    ----------
    target : path-like
        The file to be written (it need not exist).

    Returns
    -------
    Path
        ``target`` as a Path.

    Raises
    ------
    IsADirectoryError, FileNotFoundError, NotADirectoryError, PermissionError
        ``target`` is a directory; its directory does not exist, is not a directory, or is
        not writable. The exception's filename is ``target``.

    Examples
    --------
    >>> check_writable("no/such/dir/x.json")
    Traceback (most recent call last):
    ...
    FileNotFoundError: [Errno 2] directory 'no/such/dir' does not exist: 'no/such/dir/x.json'
    """
    path = Path(target)
    if _is_special(path):  # a device or FIFO (/dev/null, /dev/stdout): written in place
        if not os.access(path, os.W_OK):
            raise PermissionError(errno.EACCES, "is not writable", str(path))
        return path
    parent = _resolved(path).parent
    if path.is_dir():
        raise IsADirectoryError(errno.EISDIR, "is a directory, not a file", str(path))
    if not parent.exists():
        raise FileNotFoundError(errno.ENOENT, f"directory '{parent}' does not exist", str(path))
    _writable_directory(parent, path, f"'{parent}' is not a directory")
    return path


def check_directory(target: str | os.PathLike[str]) -> Path:
    """Raise the ``OSError`` that ``Path(target).mkdir(parents=True, exist_ok=True)`` and
    writing files in it would meet, before any work is done; creates nothing.

    Parameters
    ----------
    target : path-like
        An output directory (it need not exist).

    Returns
    -------
    Path
        ``target`` as a Path (the directory is not created).

    Raises
    ------
    NotADirectoryError, PermissionError
        ``target`` or its nearest existing ancestor is not a directory, or that directory is
        not writable. The exception's filename is ``target``.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.NamedTemporaryFile() as f:
    ...     check_directory(f"{f.name}/report")
    Traceback (most recent call last):
    ...
    NotADirectoryError: [Errno 20] '...' is a file, not a directory: '.../report'
    """
    path = Path(target)
    existing = next((d for d in (path, *path.parents) if d.exists()), Path("."))
    _writable_directory(existing, path, f"'{existing}' is a file, not a directory")
    return path


def _writable_directory(directory: Path, path: Path, not_a_directory: str) -> None:
    """Raise what writing *path* in *directory* would meet: not a directory, not writable."""
    if not directory.is_dir():
        raise NotADirectoryError(errno.ENOTDIR, not_a_directory, str(path))
    if not os.access(directory, os.W_OK):
        raise PermissionError(errno.EACCES, f"directory '{directory}' is not writable", str(path))


def _create_temp(target: Path) -> tuple[int, Path]:
    """Create an exclusive temporary file beside *target*; returns ``(fd, path)``.

    The file is created with mode 0o666 filtered by the process umask, as ``open()`` would,
    or with the mode of the existing target (so replacing a file keeps its permissions).
    """
    if target.is_dir():
        raise IsADirectoryError(errno.EISDIR, "is a directory, not a file", str(target))
    directory = target.parent
    for _ in range(100):
        tmp = directory / f".{target.name}.{secrets.token_hex(4)}.tmp"
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        except OSError as exc:
            # Name the file the caller asked for, not our temporary name.
            raise type(exc)(exc.errno, exc.strerror, str(target)) from None
        with contextlib.suppress(OSError):
            os.chmod(tmp, os.stat(target).st_mode & 0o7777)
        return fd, tmp
    raise FileExistsError(errno.EEXIST, "could not create a temporary file", str(target))


def _named(exc: OSError, target: Path) -> OSError:
    """*exc* naming *target* when it names no file (a failed write: 'No space left ...')."""
    if exc.filename is None and exc.errno is not None and exc.strerror:
        return type(exc)(exc.errno, exc.strerror, str(target))
    return exc


def _fsync_directory(directory: Path) -> None:
    """Make a rename in *directory* durable (best effort; not all platforms allow it)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_open(
    path: str | os.PathLike[str],
    mode: str = "w",
    *,
    encoding: str | None = "utf-8",
    newline: str | None = "\n",
) -> Iterator[IO[Any]]:
    """Open *path* for writing; the file appears only when the ``with`` block succeeds.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file. Its directory must exist.
    mode : {"w", "wb"}
        Text or binary.
    encoding, newline : str or None
        As for :func:`open` (text mode only). Defaults write UTF-8 with ``\\n`` line ends.

    Yields
    ------
    file object
        Write to it; do not close it yourself.

    Raises
    ------
    OSError
        When the directory does not exist or is not writable; the destination is untouched.
        Any exception raised inside the block also leaves the destination untouched.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     path = pathlib.Path(d) / "data.txt"
    ...     _ = path.write_text("old")
    ...     try:
    ...         with atomic_open(path) as f:
    ...             _ = f.write("new and half-written")
    ...             raise RuntimeError("failed half way")
    ...     except RuntimeError:
    ...         pass
    ...     print(path.read_text())
    old
    """
    if mode not in ("w", "wb"):
        raise InvalidInput(f"atomic_open: mode must be 'w' or 'wb', got {mode!r}", argument="mode")
    target = Path(path)
    if _is_special(target):  # a device or FIFO: no file to replace, write into it
        try:
            if mode == "wb":
                with open(target, "wb") as raw:
                    yield raw
            else:
                with open(target, "w", encoding=encoding, newline=newline) as text:
                    yield text
        except OSError as exc:
            if (named := _named(exc, target)) is not exc:
                raise named from exc
            raise
        return
    target = _resolved(target)
    fd, tmp = _create_temp(target)
    try:
        if mode == "wb":
            f: IO[Any] = os.fdopen(fd, "wb")
        else:
            f = os.fdopen(fd, "w", encoding=encoding, newline=newline)
        with f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and (named := _named(exc, target)) is not exc:
            raise named from exc
        raise
    _fsync_directory(target.parent)


def atomic_write_text(path: str | os.PathLike[str], text: str, *, encoding: str = "utf-8") -> None:
    """Write *text* to *path* atomically (UTF-8, ``\\n`` line ends by default).

    Parameters
    ----------
    path : str or os.PathLike
        Destination file; its directory must exist.
    text : str
        The whole new content.
    encoding : str
        Text encoding.
    """
    with atomic_open(path, "w", encoding=encoding) as f:
        f.write(text)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write the bytes *data* (the whole new content) to *path* atomically.

    As :func:`atomic_write_text`, in binary mode: the directory of *path* must exist.
    """
    with atomic_open(path, "wb", encoding=None, newline=None) as f:
        f.write(data)
