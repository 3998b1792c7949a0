"""Safe file writing: a result file is either the previous good one or the new complete one.

:func:`write_netcdf` writes to a hidden temporary file in the target's folder
(``.NAME.PID.TOKEN.part``), flushes it to disk (``fsync``) and renames it over
the target (``os.replace``, atomic on POSIX and Windows).  A kill or a full
disk during the write leaves the previous file intact; the temporary file is
removed on any error, and one left by a killed process is removed by the next
write to the same target.  :func:`write_file` does the same for any writer
(images, animations, VTK files: every output of fipymodel goes through it); a
write that fails with an OSError (a full disk, a read-only folder) raises
:class:`OutputError` naming the file.  :func:`check_output_path` refuses,
before any solving, a target that cannot be written (a missing folder, a
directory, an existing target that is not a regular file: a device, a FIFO,
a socket).
"""

from __future__ import annotations

import contextlib
import errno
import glob
import itertools
import os
import pathlib
import secrets
import shutil
import stat

__all__ = ["OutputError", "check_output_path", "write_file", "write_netcdf", "write_netcdf_new",
           "write_text"]

#: free space (bytes) under which a failed write is reported as a full disk
_FULL_DISK_MARGIN = 1 << 20


class OutputError(OSError):
    """An output file that cannot be written (missing folder, a directory, a device, a full
    disk, a read-only folder)."""


#: what an existing output target that is not a regular file is, by its stat type test
_SPECIAL_FILES = ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                  (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISSOCK, "a socket"))


def check_output_path(path, what: str = "--out", example: str = "result.nc") -> pathlib.Path:
    """The target as a Path, or :class:`OutputError` if it cannot be written."""
    target = pathlib.Path(path)
    folder = target.parent
    if target.is_dir():
        raise OutputError(f"{what} {str(path)!r} is a directory; give a file name, "
                          f"e.g. {str(target / example)!r}")
    try:
        mode = target.stat().st_mode
    except OSError:
        mode = None                                # no such file (or a dangling link)
    if mode is not None and not stat.S_ISREG(mode):
        kind = next((name for test, name in _SPECIAL_FILES if test(mode)), "a special file")
        raise OutputError(f"{what} {str(path)!r} is {kind}, not a regular file; it is left "
                          "alone: give the name of a file")
    if not folder.is_dir():
        raise OutputError(f"{what} {str(path)!r}: the folder {str(folder)!r} does not exist; "
                          "create it first")
    if not os.access(folder, os.W_OK | os.X_OK):
        why = ("is on a read-only file system" if _read_only(folder)
               else "is not writable by this user")
        raise OutputError(f"{what} {str(path)!r}: the folder {str(folder)!r} {why}")
    return target


def _read_only(folder: pathlib.Path) -> bool:
    try:
        return bool(os.statvfs(folder).f_flag & os.ST_RDONLY)
    except (OSError, AttributeError):          # no statvfs on Windows
        return False


def _temporary_name(target: pathlib.Path) -> pathlib.Path:
    return target.with_name(f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.part")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True
    return True


def _remove_stale_parts(target: pathlib.Path) -> None:
    """Remove temporary files of ``target`` left by processes that no longer run."""
    for part in target.parent.glob(glob.escape(f".{target.name}.") + "*.part"):
        pid = part.name[len(target.name) + 2:].split(".")[0]
        if pid.isdigit() and not _pid_alive(int(pid)):
            part.unlink(missing_ok=True)


def _fsync(path: pathlib.Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _megabytes(size: int) -> str:
    return f"{size / 1e6:.1f} MB" if size >= 1e5 else f"{max(size, 1) / 1e3:.0f} kB"


def _atomic(target, write, size_hint: int, check=None, what: str = "output file") -> pathlib.Path:
    """Run ``write(tmp_path)``, ``check(tmp_path)``, fsync, rename over ``target``; clean up
    on any error; an OSError (a full disk, a read-only folder) becomes OutputError."""
    target = check_output_path(target, what=what)
    _remove_stale_parts(target)
    tmp = _temporary_name(target)
    try:
        write(tmp)
        if check is not None:
            check(tmp)
        if target.exists():                       # keep the previous file's permissions
            os.chmod(tmp, stat.S_IMODE(target.stat().st_mode))
        _fsync(tmp)
        os.replace(tmp, target)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        if isinstance(exc, Exception) and _disk_full(exc, target.parent, size_hint):
            needs = f" (needs about {_megabytes(size_hint)})" if size_hint > 0 else ""
            full = OutputError(f"no space left on device writing {target}{needs}; the previous "
                               "file, if any, is unchanged")
            full.errno = errno.ENOSPC
            raise full from exc
        if isinstance(exc, OSError) and not isinstance(exc, OutputError):
            failed = OutputError(f"cannot write {what} {str(target)!r}: "
                                 f"{exc.strerror or exc}; the previous file, if any, is unchanged")
            failed.errno = exc.errno
            raise failed from exc
        raise
    if hasattr(os, "O_DIRECTORY"):            # make the rename itself durable
        with contextlib.suppress(OSError):
            fd = os.open(target.parent, os.O_RDONLY | os.O_DIRECTORY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
    return target


def _disk_full(exc: Exception, folder: pathlib.Path, size_hint: int) -> bool:
    """Whether a failed write was a full disk (HDF5 errors do not carry the errno: other
    errors count when the folder has little room left; a ValueError, such as a refused
    value, or an OSError with another system errno, such as EROFS, never does)."""
    if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, getattr(errno, "EDQUOT", -1)):
        return True
    if isinstance(exc, ValueError) or (isinstance(exc, OSError) and (exc.errno or 0) > 0):
        return False
    try:
        return shutil.disk_usage(folder).free < size_hint + _FULL_DISK_MARGIN
    except OSError:
        return False


def write_netcdf(ds, path, check=None) -> pathlib.Path:
    """Write the xarray Dataset ``ds`` to ``path`` atomically (see the module docstring);
    ``check(tmp_path)``, if given, may raise to refuse the written file before the rename."""
    return _atomic(path, ds.to_netcdf, int(ds.nbytes), check)


def write_netcdf_new(ds, base) -> pathlib.Path:
    """Write ``ds`` to ``base``, or if that exists to ``STEM-1.nc``, ``STEM-2.nc``, ...:
    the first free name, claimed at once by an exclusive create so that no other
    run takes it (never overwrites; the claimed name is released if the write fails)."""
    base = pathlib.Path(base)
    for k in itertools.count():
        target = base if k == 0 else base.with_name(f"{base.stem}-{k}{base.suffix}")
        try:
            with open(target, "x"):
                break
        except FileExistsError:
            continue
        except OSError as exc:                 # a read-only folder, a full disk
            raise OutputError(f"cannot write output file {str(target)!r}: "
                              f"{exc.strerror or exc}") from exc
    try:
        return write_netcdf(ds, target)
    except BaseException:
        target.unlink(missing_ok=True)
        raise


def write_text(text: str, path) -> pathlib.Path:
    """Write ``text`` to ``path`` atomically (UTF-8)."""
    return _atomic(path, lambda tmp: tmp.write_text(text, encoding="utf-8"), len(text.encode()))


def write_file(path, write, size_hint: int = 0, check=None,
               what: str = "output file") -> pathlib.Path:
    """Write ``path`` atomically with ``write(tmp_path)``, any writer (an image, a GIF, a VTK
    file): it writes the temporary file ``tmp_path``, whose name does not end in the
    target's extension (give writers the format explicitly).  ``size_hint``: the bytes
    expected, if known (for the full-disk message); ``check`` as in :func:`write_netcdf`;
    ``what`` names the file in messages."""
    return _atomic(path, write, int(size_hint), check, what)
