"""Output files and directories of the offline commands: one rule for a path that cannot be written
(no ROS import).

A command's output path is user input like any other: a directory where a file is wanted, a file
where a directory is wanted, a read-only or missing parent. Each is refused with one line naming
the path and the operating system's reason (``plots/x.png: cannot write: Not a directory``); the
command prefixes the option (``--plot``). A file is written to a temporary name beside it and
renamed into place, so a failed write (disk full) never leaves half a file under the name asked for.
"""
import contextlib
import os


class OutputError(ValueError):
    """An output path that cannot be written: ``<path>: cannot write: <reason>``."""


def cannot_write(path, exc):
    """The OutputError of ``path`` after the OSError ``exc``."""
    return OutputError(f'{path}: cannot write: {exc.strerror or exc}')


def output_directory(path):
    """Create the directory ``path`` (and its parents) unless it exists; returns ``path``. OutputError
    when it is a file or cannot be created."""
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as exc:
        raise cannot_write(path, exc) from None
    return path


def _temporary_beside(path):
    return os.path.join(os.path.dirname(path) or '.', f'.{os.path.basename(path)}.tmp-{os.getpid()}')


def check_writable(path):
    """OutputError now when the file ``path`` cannot be written (its directory missing or read-only,
    ``path`` a directory), for an output written only at the end of a long run; leaves nothing behind."""
    if os.path.isdir(path):
        raise OutputError(f'{path}: cannot write: Is a directory')
    tmp = _temporary_beside(path)
    try:
        with open(tmp, 'w', encoding='utf-8'):
            pass
    except OSError as exc:
        raise cannot_write(path, exc) from None
    finally:
        with contextlib.suppress(OSError):
            os.remove(tmp)


@contextlib.contextmanager
def output_file(path):
    """Yields a temporary path beside ``path`` to write to; renamed to ``path`` when the block ends
    without an error, removed otherwise. An OSError inside the block (or from the rename) becomes
    OutputError naming ``path``."""
    tmp = _temporary_beside(path)
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as exc:
        raise cannot_write(path, exc) from None
    finally:
        with contextlib.suppress(OSError):
            os.remove(tmp)


@contextlib.contextmanager
def for_option(option):
    """An OutputError raised inside names the command-line ``option`` that gave the path first
    (``--plot plots/x.png: cannot write: Not a directory``)."""
    try:
        yield
    except OutputError as exc:
        raise OutputError(f'{option} {exc}') from None
