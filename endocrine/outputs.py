"""Writing a command's outputs safely: never onto one of its inputs, never into a folder that
is not there, never half-written (a temporary file in the same folder, then an atomic rename).

>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> atomic_write(d / "out.txt", "hello")
>>> (d / "out.txt").read_text()
'hello'
>>> try:
...     atomic_write(d / "out.txt", "again", inputs=[d / "out.txt"], option="-o")
... except OutputError as e:
...     print(str(e).replace(str(d), "D"))
-o: 'D/out.txt' is an input of this command; refusing to overwrite it
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Iterable, Iterator

import click


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_MODE = 0o666 & ~_umask()     # what an ordinary open() would have created


class OutputError(click.UsageError):
    """An output path that cannot be used (exit status 2, a one-line message)."""


def _same(a: Path, b: Path) -> bool:
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    except OSError:
        pass
    return os.path.realpath(a) == os.path.realpath(b)


def check_output(path, inputs: Iterable = (), option: str | None = None, folder: bool = False) -> Path:
    """The output path, or :class:`OutputError` saying why it cannot be written: its folder is
    missing, it is a folder (or, with ``folder=True``, a file), or it is one of ``inputs``."""
    p = Path(path)
    who = f"{option}: " if option else ""
    try:
        if str(path) == "" or "\x00" in str(path):
            raise OutputError(f"{who}an output path is needed")
        for i in inputs:
            if i is not None and _same(p, Path(i)):
                raise OutputError(f"{who}'{path}' is an input of this command; refusing to overwrite it")
        if folder:
            if p.exists() and not p.is_dir():
                raise OutputError(f"{who}'{path}' is a file; give a folder")
            return p
        if p.is_dir():
            raise OutputError(f"{who}'{path}' is a folder; give a file name")
        parent = p.parent if str(p.parent) else Path(".")
        if not parent.is_dir():
            raise OutputError(f"{who}the folder '{parent}' does not exist")
        if not os.access(parent, os.W_OK):
            raise OutputError(f"{who}the folder '{parent}' is not writable")
    except OSError as e:        # e.g. a file name longer than the system allows
        raise OutputError(f"{who}cannot write '{str(path)[:80]}': {e.strerror or e}") from None
    return p


@contextlib.contextmanager
def atomic_output(path, inputs: Iterable = (), option: str | None = None) -> Iterator[Path]:
    """A temporary path next to ``path`` (same suffix, so writers that go by the extension
    work) to write to; renamed onto ``path`` when the block ends without an exception,
    removed otherwise. A device or pipe (``/dev/null``, ``/dev/stdout``) is written directly."""
    p = check_output(path, inputs, option)
    if p.exists() and not p.is_file():
        # a device, pipe or socket (/dev/null, /dev/stdout): written in place, never replaced
        yield p
        return
    parent = p.parent if str(p.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name[:80]}.", suffix=".tmp" + p.suffix, dir=parent)
    os.close(fd)
    tmp = Path(tmp)
    os.chmod(tmp, _MODE)
    try:
        yield tmp
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def atomic_write(path, data: str | bytes, inputs: Iterable = (), option: str | None = None) -> None:
    """Write text or bytes to ``path`` atomically (see :func:`atomic_output`)."""
    with atomic_output(path, inputs, option) as tmp:
        if isinstance(data, bytes):
            tmp.write_bytes(data)
        else:
            tmp.write_text(data, encoding="utf-8")
