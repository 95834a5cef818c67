"""Writing files so that nothing is lost or half-written.

A file is written to a temporary name in its own folder and renamed into place only when complete,
so a reader (or a crash) never sees part of it.  An output folder is built as a hidden sibling and
swapped in whole at the end.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator, Mapping
from io import StringIO
from pathlib import Path

import numpy as np

from quadpilot.errors import InputError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: str | os.PathLike[str], write: Callable[[Path], None]) -> Path:
    """Call ``write(temporary_path)`` and move the result to ``path`` only if it succeeded."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part",
                                         dir=target.parent)
    os.close(handle)
    temporary_path = Path(temporary)
    try:
        write(temporary_path)
        temporary_path.chmod(0o666 & ~_umask())  # mkstemp makes it private; give the usual mode
        os.replace(temporary_path, target)
    except BaseException:
        temporary_path.unlink(missing_ok=True)
        raise
    return target


def refuse_path_under_a_file(target: Path) -> None:
    """Refuse, in one line, an output folder that is, or would be inside, an existing file."""
    for folder in (target, *target.parents):
        if folder.exists() and not folder.is_dir():
            what = "output path" if folder == target else f"{folder}"
            raise InputError(f"{target}: {what} exists and is not a folder")


def _refuse_unsafe_target(target: Path) -> None:
    """Refuse an output folder that cannot be made, or must not be replaced whole."""
    refuse_path_under_a_file(target)
    here = target.resolve()
    special = {Path(here.anchor): "the filesystem root"}
    with contextlib.suppress(RuntimeError, KeyError):  # no home folder known: nothing to guard
        special[Path.home().resolve()] = "your home folder"
    if here in special or here == Path.cwd() or here in Path.cwd().parents:
        what = special.get(here, "the current folder" if here == Path.cwd()
                           else "a folder that holds the current folder")
        raise InputError(f"{target}: refusing to write into {what}, which would be replaced "
                         f"whole; name a new folder inside it, e.g. {target / 'run'}")


def require_parquet() -> None:
    """Check, before any work, that Parquet files can be written (pyarrow is installed)."""
    try:
        import pyarrow
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        raise InputError("--parquet needs pyarrow, which is not installed: "
                         "pip install 'quadpilot[parquet]'") from None


@contextlib.contextmanager
def staged_directory(path: str | os.PathLike[str], force: bool = False) -> Iterator[Path]:
    """Yield an empty folder to write into; on success it replaces ``path`` whole.

    An existing, non-empty ``path`` is refused unless ``force`` is true, in which case it is
    replaced (never mixed with the new files).  If the body raises, nothing at ``path`` changes.
    Refused up front (:class:`InputError`): a path under an existing file, and a folder that must
    not be replaced whole: the current folder or one holding it, the filesystem root, the home
    folder.
    """
    target = Path(os.path.normpath(path))  # "run/" is "run", "run/.." is "."
    _refuse_unsafe_target(target)
    if target.is_dir() and any(target.iterdir()) and not force:
        raise InputError(f"{target}: output folder exists and is not empty (pass --force to "
                         "replace it)")
    created = [folder for folder in (target.parent, *target.parent.parents) if not folder.exists()]
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".part",
                                        dir=target.parent))
    except OSError as error:
        _remove_empty(created)
        raise InputError(f"{target}: cannot create the output folder: "
                         f"{error.strerror or error}") from None
    retired: Path | None = None
    try:
        staging.chmod(0o777 & ~_umask())
        yield staging
        if target.exists():
            retired = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old",
                                            dir=target.parent))
            os.replace(target, retired / target.name)
            os.replace(staging, target)
            shutil.rmtree(retired, ignore_errors=True)
        else:
            os.replace(staging, target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        if retired is not None and not (target.exists() or target.is_symlink()):
            with contextlib.suppress(OSError):
                os.replace(retired / target.name, target)  # put the old folder back
        if retired is not None:
            with contextlib.suppress(OSError):
                retired.rmdir()
        _remove_empty(created)
        raise


def _remove_empty(created: list[Path]) -> None:
    """Remove the folders a call made (innermost first) if they are still empty."""
    for folder in created:
        with contextlib.suppress(OSError):
            folder.rmdir()


def write_csv(path: str | os.PathLike[str], columns: Mapping[str, np.ndarray]) -> Path:
    """Write ``columns`` (name to (n,) array, in order) as CSV with a header row, complete or not
    at all (:func:`atomic_write`).

    Every value is written as a float64 in the shortest form that reads back as the same float64
    (``620.5047874715939``, ``-0``, ``1e-7``, ``0.00001``, ``nan``, ``inf``, ``-inf``), so
    ``float()``, ``np.loadtxt`` or pyarrow give back the very values, the sign of zero included
    (pandas too with its round-trip parser, the only one from pandas 3.1); only the sign and
    payload of a NaN are not kept.  The header holds the names as they are
    (quoted only where a name holds a comma, a quote or a line break).  pyarrow's CSV writer
    formats the numbers: several times faster than ``np.savetxt``.
    """
    import pyarrow as pa
    import pyarrow.csv as pa_csv

    names = list(columns)
    # Arrow arrays over the columns' own memory; pa.array() would import pandas first (0.3 s)
    arrays = []
    for values in columns.values():
        data = np.asarray(values, dtype=np.float64)
        if data.ndim != 1:
            raise ValueError(f"write_csv: a column must have shape (n,), not {data.shape}")
        data = np.ascontiguousarray(data)
        arrays.append(pa.Array.from_buffers(pa.float64(), len(data), [None, pa.py_buffer(data)]))
    table = pa.Table.from_arrays(arrays, names=names)
    header = StringIO()
    csv.writer(header, lineterminator="\n").writerow(names)

    def write(temporary: Path) -> None:
        with open(temporary, "wb") as handle:
            handle.write(header.getvalue().encode("utf-8"))
            pa_csv.write_csv(table, handle,
                             write_options=pa_csv.WriteOptions(include_header=False))

    return atomic_write(path, write)


def write_json(path: str | os.PathLike[str], data: object) -> Path:
    """Write ``data`` as indented JSON, complete or not at all (NaN is refused: use None)."""
    text = json.dumps(data, indent=2, allow_nan=False) + "\n"

    def write(temporary: Path) -> None:
        temporary.write_text(text, encoding="utf-8")

    return atomic_write(path, write)
