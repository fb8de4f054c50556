"""Output directories that are complete or clearly not.

* :func:`locked_output_dir` holds an exclusive lock on a directory for the
  duration of a run (a lock file ``.NAME.lock`` beside it), so a second run
  into the same directory is refused at once instead of mixing its files;
  it removes what a killed run left behind (``*.part`` files and staging
  directories), and removes the directories it created if the run is refused
  or fails before writing anything.
* :func:`staged_write` writes a run into a fresh staging directory beside the
  target and moves it into place at the end, the completion marker last.
"""

from __future__ import annotations

import contextlib
import errno
import os
import pathlib
import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator

from .errors import OutputError

__all__ = ["locked_output_dir", "staged_write", "remove_leftovers", "OutputBusyError"]

try:
    import fcntl
except ImportError:  # pragma: no cover - non-POSIX
    fcntl = None

_HELD: dict[str, list] = {}  # lock path -> [fd, depth]: re-entrant within one process


class OutputBusyError(OutputError):
    """Another run holds the lock of the output directory."""


def _spot(out: pathlib.Path) -> tuple[pathlib.Path, str]:
    """Where the lock and staging directories of ``out`` go, and their name prefix.

    Beside ``out`` (``.NAME.lock``, ``.NAME.*.part``); inside it when only
    ``out`` itself is writable (``--out .`` in a directory whose parent is not).
    """
    if out.is_dir() and out.parent.is_dir() and not os.access(out.parent, os.W_OK):
        return out, ".l1coord"
    return out.parent, f".{out.name}"


def _lock_path(out: pathlib.Path) -> pathlib.Path:
    spot, prefix = _spot(out)
    return spot / f"{prefix}.lock"


def _missing_parents(out: pathlib.Path) -> list[pathlib.Path]:
    missing = []
    p = out.parent
    while not p.exists() and p != p.parent:
        missing.append(p)
        p = p.parent
    return missing


def _acquire(lock: pathlib.Path, out: pathlib.Path) -> int:
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as exc:
            raise OutputError(
                f"cannot write into {str(lock.parent)!r}: {exc.strerror or exc}"
            ) from None
        try:
            if fcntl is not None:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                try:
                    holder = lock.read_text().strip()
                except OSError:
                    holder = ""
                raise OutputBusyError(
                    f"the output directory {str(out)!r} is in use "
                    f"by another l1coord run{f' (process {holder})' if holder else ''}; wait "
                    "for it to finish or choose another output directory"
                ) from None
            raise OutputError(f"cannot lock {str(lock)!r}: {exc.strerror or exc}") from None
        try:  # the file may have been removed by its previous holder: lock the new one
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if same:
            os.ftruncate(fd, 0)
            os.write(fd, str(os.getpid()).encode())
            return fd
        os.close(fd)


def remove_leftovers(out: pathlib.Path) -> None:
    """Remove the ``*.part`` files and staging directories a killed run left behind.

    Call it only while holding the directory's lock.
    """
    out = pathlib.Path(os.path.abspath(out))
    spot, prefix = _spot(out)
    if spot.is_dir():
        for p in spot.glob(f"{prefix}.*.part"):
            shutil.rmtree(p, ignore_errors=True) if p.is_dir() else _unlink(p)
    if out.is_dir():  # temporaries of atomic writes: .NAME.XXXX.part
        for p in sorted(out.rglob(".*.part"), reverse=True):
            shutil.rmtree(p, ignore_errors=True) if p.is_dir() else _unlink(p)


def _unlink(p: pathlib.Path) -> None:
    try:
        p.unlink()
    except OSError:
        pass


@contextlib.contextmanager
def locked_output_dir(out_dir: str | os.PathLike) -> Iterator[pathlib.Path]:
    """Hold the output directory's lock for a run; clean up leftovers first.

    The directory itself is not created here (the run's writer creates it),
    so a run refused before writing leaves nothing behind; parent directories
    created for the lock file are removed again if they stay empty.

    Raises
    ------
    OutputBusyError
        Another run holds the lock.
    OutputError
        The location is not a writable directory.
    """
    out = pathlib.Path(os.path.abspath(out_dir))
    if out.exists() and not out.is_dir():
        raise OutputError(f"the output directory {str(out)!r} exists and is not a directory")
    if out.is_dir() and not os.access(out, os.W_OK):
        raise OutputError(f"the output directory {str(out)!r} is not writable")
    lock = _lock_path(out)
    key = os.path.abspath(lock)
    if key in _HELD:
        _HELD[key][1] += 1
        try:
            yield out
        finally:
            _HELD[key][1] -= 1
        return
    created = _missing_parents(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        _remove_empty(created)
        raise OutputError(
            f"cannot create the output directory {str(out)!r}: {exc.strerror or exc}"
        ) from None
    try:
        fd = _acquire(lock, pathlib.Path(out_dir))
    except BaseException:
        _remove_empty(created)
        raise
    _HELD[key] = [fd, 1]
    try:
        remove_leftovers(out)
        yield out
    finally:
        del _HELD[key]
        _unlink(lock)
        os.close(fd)
        _remove_empty(created)


def _remove_empty(dirs: Iterable[pathlib.Path]) -> None:
    for d in dirs:  # deepest first
        try:
            d.rmdir()
        except OSError:
            break


def staged_write(
    out_dir: str | os.PathLike,
    write: Callable[[pathlib.Path], None],
    *,
    owned: Iterable[str] = (),
    marker: str = "metrics.json",
) -> pathlib.Path:
    """Write a run into a staging directory, then move it into ``out_dir``.

    ``write(stage)`` writes every file of the run under ``stage``, the
    completion ``marker`` included.  Only then is the run moved into place: a
    new directory is renamed in one step; into an existing one, the old
    ``marker`` is removed first, then the old entries named in ``owned`` (and
    those the new run writes) are replaced, and the new ``marker`` is moved
    last.  An interrupted run therefore leaves either the previous run intact
    or a directory without ``marker``, never a mix under a marker; files of
    the directory that are not the run's are kept.

    Returns
    -------
    pathlib.Path
        ``out_dir``.
    """
    out = pathlib.Path(os.path.abspath(out_dir))
    with locked_output_dir(out):
        spot, prefix = _spot(out)
        try:
            stage = pathlib.Path(tempfile.mkdtemp(dir=spot, prefix=f"{prefix}.", suffix=".part"))
        except OSError as exc:
            raise OutputError(f"cannot write into {str(spot)!r}: {exc.strerror or exc}") from None
        try:
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(stage, 0o777 & ~umask)
            write(stage)
            if not out.exists():
                os.rename(stage, out)
                return out
            trash = pathlib.Path(
                tempfile.mkdtemp(dir=spot, prefix=f"{prefix}.", suffix=".old.part")
            )
            try:
                if (out / marker).exists():
                    os.replace(out / marker, trash / marker)
                names = {p.name for p in stage.iterdir()} | set(owned)
                for name in sorted(names - {marker}):
                    if os.path.lexists(out / name):
                        os.replace(out / name, trash / name)
                    if os.path.lexists(stage / name):
                        os.replace(stage / name, out / name)
                if (stage / marker).exists():
                    os.replace(stage / marker, out / marker)
            finally:
                shutil.rmtree(trash, ignore_errors=True)
        except OutputError:
            raise
        except OSError as exc:
            raise OutputError(
                f"cannot write the outputs into {str(out)!r}: {exc.strerror or exc}"
            ) from None
        finally:
            shutil.rmtree(stage, ignore_errors=True)
    return out
