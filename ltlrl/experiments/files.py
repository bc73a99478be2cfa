"""Output folders and result files of the commands (``plan``, ``compare``, ``cluster``,
``run``, ``reproduce``).

- :func:`check_output_folder` is called by every command **before any work**: an ``--out``
  that is an existing file, lies under a file, or cannot be written is reported at once
  (``FileExistsError`` / ``NotADirectoryError`` / ``PermissionError`` with a message naming
  the path), not after minutes of training. It leaves nothing behind (its write test is an
  empty folder, removed at once).
- :func:`write_text_atomic` and :func:`atomic_path` write a result file through a temporary
  file in the same folder and :func:`os.replace` it into place, so an interrupted command
  (Ctrl-C, a crash, a full disk) leaves either the previous file or the complete new one,
  never a truncated JSON.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["check_output_folder", "write_text_atomic", "atomic_path", "jsonable"]


def check_output_folder(out: str | os.PathLike, *, what: str = "output folder") -> Path:
    """Check that ``out`` is, or can be created as, a writable folder; leave nothing behind.

    Returns ``Path(out)``. Raises:

    - ``ValueError`` for an empty path;
    - ``FileExistsError`` when ``out`` is an existing file (or anything but a folder);
    - ``NotADirectoryError`` when a parent of ``out`` is a file;
    - ``PermissionError`` when ``out`` (or the nearest existing parent, in which it would be
      created) is not writable.
    """
    if not str(out).strip():
        raise ValueError(f"Expected an {what}, got an empty path")
    path = Path(out)
    if path.exists():
        if not path.is_dir():
            raise FileExistsError(f"Expected an {what}, got {str(out)!r}, which is an existing "
                                  f"file; pass a folder")
        _check_writable(path, out, what)
        return path
    for parent in path.absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise NotADirectoryError(f"Expected an {what}, got {str(out)!r}, but {parent} "
                                         f"is a file, not a folder")
            _check_writable(parent, out, what)
            return path
        if parent.is_symlink():  # a dangling link: mkdir would fail on it
            raise NotADirectoryError(f"Expected an {what}, got {str(out)!r}, but {parent} is a "
                                     f"broken symbolic link")
    return path  # pragma: no cover - the root always exists


def _check_writable(folder: Path, out: object, what: str) -> None:
    """``PermissionError`` unless something can be created in ``folder``: ``os.access``
    first, then (it says yes to root on file systems that refuse everybody, e.g. ``/sys``)
    an empty folder made and removed at once."""
    where = "" if Path(out).absolute() == folder.absolute() else ", where it would be created"
    reason = None
    if not os.access(folder, os.W_OK | os.X_OK):
        reason = "no permission to write"
    else:
        probe = folder / f".ltlrl-write-test-{os.getpid()}"
        try:
            probe.mkdir()
        except FileExistsError:
            pass
        except OSError as exc:
            reason = f"cannot write ({exc.strerror or exc})"
        else:
            probe.rmdir()
    if reason is not None:
        raise PermissionError(f"Expected a writable {what}, got {str(out)!r}: {reason} in "
                              f"{folder}{where}")


def _temporary(path: Path) -> Path:
    # same folder (os.replace is atomic only within one file system), same suffix (matplotlib
    # and numpy choose the format from it), hidden and unique to this process
    return path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Context manager: a temporary path to write ``path``'s content to; on success it is
    moved onto ``path`` with :func:`os.replace`, on any exception (Ctrl-C included) it is
    removed and ``path`` is left as it was.

    ``with atomic_path(out / "plan.png") as tmp: fig.savefig(tmp)``
    """
    path = Path(path)
    tmp = _temporary(path)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except FileNotFoundError:
            pass
        raise


def write_text_atomic(path: str | os.PathLike, text: str, *, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_path`); returns ``Path(path)``."""
    path = Path(path)
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding=encoding) as fh:
            fh.write(text)
    return path


def jsonable(x: Any) -> Any:
    """``x`` with numpy arrays and scalars turned into lists, ints and floats, tuples into
    lists and dict keys into strings, recursively (what :func:`json.dumps` accepts)."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.floating):
        return float(x)
    return x
