"""The files we write for a user -- bags, plots: never half a file under the user's name.

A file is written under a temporary name beside its own, ``NAME.partial-PID``, and renamed onto
``NAME`` once it is complete (``OutputFile``, ``written``); a failure removes the temporary
file, so the name holds the complete file or whatever it held before. A crash (kill -9) may
leave a ``.partial-PID`` file: a bag there is completed by ``robot-control bag recover``. A
symbolic link is followed (the file it names is replaced, the link stays); a device or a pipe
(``/dev/null``, ``/dev/stdout``) is written directly, there being nothing to rename onto it.
Files are compared by identity -- device and inode -- never by name (``same_file``).
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

PARTIAL = '.partial-'  # NAME.partial-PID: a file still being written (or left by a crash)


def partial_name(path: Path, pid: int) -> Path:
    """``NAME.partial-PID``: where process ``pid`` writes ``path`` until it is complete."""
    return path.with_name(f'{path.name}{PARTIAL}{pid}')


def same_file(a: str | Path, b: str | Path) -> bool:
    """True when ``a`` and ``b`` are one file: the same device and inode (a hard link, a
    symbolic link, another spelling of the path), or the same path where one does not exist."""
    try:
        return os.path.samefile(a, b)
    except OSError:  # (one of them does not exist yet)
        return Path(a).resolve() == Path(b).resolve()


class OutputFile:
    """``path`` written under ``temporary`` and renamed onto it by ``commit``; ``discard``
    removes what was written. ``direct`` where ``path`` is a device or a pipe (written as it
    is)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.target = Path(os.path.realpath(self.path))  # (a symbolic link: the file it names)
        self.direct = self.target.exists() and not self.target.is_file() \
            and not self.target.is_dir()
        if self.direct:
            self.temporary = self.target
            return
        self.temporary = first = partial_name(self.target, os.getpid())
        number = 0
        while os.path.lexists(self.temporary):  # a crash's leftover (a recycled pid): kept
            number += 1
            self.temporary = first.with_name(f'{first.name}-{number}')

    def commit(self) -> None:
        """Put the complete file in place of ``path`` (one rename: never half of it)."""
        if not self.direct:
            os.replace(self.temporary, self.target)

    def discard(self) -> None:
        """Remove what was written (idempotent)."""
        if not self.direct:
            try:
                os.unlink(self.temporary)
            except FileNotFoundError:
                pass

    def error(self, error: OSError) -> OSError:
        """``error`` as the user's file's: its name, not the temporary one."""
        return OSError(error.errno, error.strerror or str(error), str(self.path))


@contextmanager
def written(path: str | Path) -> Iterator[Path]:
    """The name to write ``path`` under (its folder made); once the block ends, the file is
    put in place; an exception in it removes the file (an OSError is raised again with the
    user's file name)."""
    output = OutputFile(path)
    try:
        output.target.parent.mkdir(parents=True, exist_ok=True)
        yield output.temporary
        output.commit()
    except OSError as error:
        output.discard()
        raise output.error(error) from None
    except BaseException:
        output.discard()
        raise
