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
import errno
import os
import stat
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


class OutputPath(click.Path):
    """A click path for an output: an empty one is a usage error (not "write to stdout")."""

    def convert(self, value, param, ctx):
        if isinstance(value, (str, bytes)) and not str(value).strip():
            self.fail("an empty path names no file; give a file name", param, ctx)
        return super().convert(value, param, ctx)


class InputPath(click.Path):
    """A click path for an input file that must exist and be a regular file: reading a named
    pipe no process writes to would wait forever, and a device such as /dev/zero never ends."""

    def __init__(self, **kw):
        super().__init__(exists=True, dir_okay=False, **kw)

    def convert(self, value, param, ctx):
        value = super().convert(value, param, ctx)
        try:
            regular = stat.S_ISREG(os.stat(value).st_mode)
        except (OSError, ValueError):
            regular = True                  # (the reader says what is wrong with it)
        if not regular:
            self.fail(f"'{value}' is not a regular file (a device, pipe or socket); give a file", param, ctx)
        return value


def force_option(f):
    """``--force``: let an output replace an existing model, TOML or database file."""
    return click.option("--force", is_flag=True, help="let an output replace an existing .endo, .toml or "
                        "database file (never one of the command's own inputs)")(f)


SQLITE_MAGIC = b"SQLite format 3\x00"
PRECIOUS = {".endo": "a model", ".toml": "a TOML file (a scenario, an experiment or parameters)",
            ".sqlite": "a database", ".sqlite3": "a database", ".db": "a database"}


def precious(p: Path) -> str | None:
    """What an existing file is, when an output must not replace it without --force: a model,
    a TOML file or a database (by its name, or an SQLite file by its first bytes)."""
    try:
        if not p.is_file():
            return None
        what = PRECIOUS.get(p.suffix.lower())
        if what:
            return what
        with open(p, "rb") as fh:
            return "an SQLite database" if fh.read(16) == SQLITE_MAGIC else None
    except OSError:
        return None


def _same(a: Path, b: Path) -> bool:
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    except OSError:
        pass
    return os.path.realpath(a) == os.path.realpath(b)


def check_output(path, inputs: Iterable = (), option: str | None = None, folder: bool = False,
                 force: bool = False) -> Path:
    """The output path, or :class:`OutputError` saying why it cannot be written: its folder is
    missing, it is a folder (or, with ``folder=True``, a file), it is one of ``inputs`` (even
    with ``force``), or it is an existing model, TOML or database file (unless ``force``)."""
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
        what = None if force else precious(p)
        if what:
            raise OutputError(f"{who}'{path}' exists and is {what}; refusing to replace it (--force replaces it)")
        parent = p.parent if str(p.parent) else Path(".")
        if not parent.is_dir():
            raise OutputError(f"{who}the folder '{parent}' does not exist")
        if not os.access(parent, os.W_OK) and not (p.exists() and _in_place(p)):
            # (a device or pipe that exists, /dev/null or /dev/stdout, is written where it is)
            raise OutputError(f"{who}the folder '{parent}' is not writable")
    except OSError as e:        # e.g. a file name longer than the system allows
        raise OutputError(f"{who}cannot write '{str(path)[:80]}': {e.strerror or e}") from None
    return p


def _in_place(p: Path) -> bool:
    """Whether ``p`` is written where it is, not replaced by a renamed file: a device, a pipe,
    or a name under /dev or /proc, or a link to one (``/dev/stdout`` is a link to the shell's
    file or pipe, which a rename would replace with a file of the same name)."""
    if p.exists() and not p.is_file():
        return True
    q = os.path.abspath(p)
    for _ in range(40):                 # the name, and each link it goes through
        if q.startswith(("/dev/", "/proc/")):
            return True
        if not os.path.islink(q):
            return False
        q = os.path.abspath(os.path.join(os.path.dirname(q), os.readlink(q)))
    return False


@contextlib.contextmanager
def _written_in_place(p: Path, path, who: str) -> Iterator[Path]:
    """``p`` to write to directly. A pipe is opened without blocking first: with no process
    reading it, opening it would wait forever, so that is an error; with one, the pipe is held
    open until the block ends (a reader that saw no writer left would stop at end of file)."""
    try:
        mode = os.stat(p).st_mode
    except OSError:
        mode = 0
    if stat.S_ISSOCK(mode):
        raise OutputError(f"{who}'{path}' is a socket, not a file; give a file name")
    if stat.S_ISBLK(mode):
        raise OutputError(f"{who}'{path}' is a block device (a disk); refusing to write to it")
    held = None
    if stat.S_ISFIFO(mode):
        try:
            held = os.open(p, os.O_WRONLY | os.O_NONBLOCK)
        except OSError as e:
            if e.errno == errno.ENXIO:
                raise OutputError(f"{who}'{path}' is a named pipe that no process is reading; start the "
                                  "reader first (e.g. 'cat PIPE &'), or give a file name") from None
            raise click.ClickException(f"{who}cannot write '{path}': {e.strerror or e}") from None
    try:
        yield p
    except OSError as e:
        if e.errno is None:
            raise
        raise click.ClickException(f"{who}cannot write '{path}': {e.strerror or e}") from None
    finally:
        if held is not None:
            os.close(held)


@contextlib.contextmanager
def atomic_output(path, inputs: Iterable = (), option: str | None = None, force: bool = False) -> Iterator[Path]:
    """A temporary path next to ``path`` (same suffix, so writers that go by the extension
    work) to write to; renamed onto ``path`` when the block ends without an exception,
    removed otherwise. A device or pipe (``/dev/null``, ``/dev/stdout``) is written directly;
    a named pipe only while a process reads it (else an error, never a wait), a socket or a
    disk never."""
    p = check_output(path, inputs, option, force=force)
    if _in_place(p):
        with _written_in_place(p, path, f"{option}: " if option else "") as target:
            yield target
        return
    parent = p.parent if str(p.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name[:80]}.", suffix=".tmp" + p.suffix, dir=parent)
    except OSError as e:        # a folder that takes no new files (/sys, /proc, a read-only mount)
        raise click.ClickException(f"{option + ': ' if option else ''}cannot write '{path}': "
                                   f"{e.strerror or e}; nothing was written") from None
    os.close(fd)
    tmp = Path(tmp)
    os.chmod(tmp, _MODE)
    try:
        yield tmp
        os.replace(tmp, p)
    except BaseException as e:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(e, OSError) and e.errno is not None:     # a full disk, a file-size limit, ...
            raise click.ClickException(f"{option + ': ' if option else ''}cannot write '{path}': "
                                       f"{e.strerror or e}; nothing was written") from None
        raise


def atomic_write(path, data: str | bytes, inputs: Iterable = (), option: str | None = None,
                 force: bool = False) -> None:
    """Write text or bytes to ``path`` atomically (see :func:`atomic_output`)."""
    with atomic_output(path, inputs, option, force) as tmp:
        if isinstance(data, bytes):
            tmp.write_bytes(data)
        else:
            tmp.write_text(data, encoding="utf-8")
