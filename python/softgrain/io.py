"""Files: atomic writes, the CSV time series, ParaView frames, the output dir, and
:func:`open_input`, which every reader of a file a user names opens it with.

Every file softgrain writes goes through :func:`_atomic_path`: the content is
written to a temporary file in the target's directory, flushed and fsync'ed,
then moved onto the target with :func:`os.replace`. A crash leaves either the
old file or the new one, never a truncated one, and an exception while writing
leaves the old file untouched and removes the temporary file.
"""

from __future__ import annotations

import contextlib
import csv
import io
import os
import re
import socket
import stat
import tempfile
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path

import numpy as np

from softgrain.errors import OutputError

#: Marker in the names of temporary files, so a crashed run's leftovers are
#: recognisable (and removed by ``prepare_output_dir(..., overwrite=True)``).
TMP_MARKER = ".sgtmp-"

_INT_RE = re.compile(r"^[+-]?\d+$")

# mkstemp creates files with mode 0600; give outputs the usual umask-based mode.
_UMASK = os.umask(0o022)
os.umask(_UMASK)


# --------------------------------------------------------------------------- #
# input files
# --------------------------------------------------------------------------- #
_KINDS = ((stat.S_ISFIFO, "a named pipe (FIFO)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))  # fmt: skip


class NotARegularFile(OSError):
    """An input path that names a pipe, a device or a socket: reading it could block for ever
    (a FIFO with no writer) or never end (``/dev/zero``). Its ``strerror`` says what it is and
    what was expected (``a named pipe (FIFO), not a regular file; expected ...``); the readers
    quote it as they quote any OSError's."""

    def __init__(self, path: str, what: str):
        super().__init__(what)
        self.strerror, self.filename = what, path

    def __str__(self) -> str:
        return f"{self.filename} is {self.strerror}"


def _refuse_special(mode: int, path: str, expected: str) -> None:
    if stat.S_ISDIR(mode):
        raise IsADirectoryError(21, os.strerror(21), path)  # as open() says it
    for test, kind in _KINDS:
        if test(mode):
            raise NotARegularFile(path, f"{kind}, not a regular file; expected {expected}")
    if not stat.S_ISREG(mode):
        raise NotARegularFile(path, f"not a regular file; expected {expected}")


def special_kind(path: str | os.PathLike) -> str | None:
    """What ``path`` is when it is there but neither a regular file nor a directory (``a named
    pipe (FIFO)``, ``a character device``...), else None; never opens it."""
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):
        return None
    if stat.S_ISREG(mode) or stat.S_ISDIR(mode):
        return None
    return next((kind for test, kind in _KINDS if test(mode)), "not a regular file")


def check_input(path: str | os.PathLike, expected: str) -> None:
    """Raise :class:`NotARegularFile` (an OSError) if ``path`` is a pipe, a device or a socket,
    IsADirectoryError for a directory, and what ``os.stat`` raises (FileNotFoundError...),
    without opening it: for readers that open the file by its name themselves (h5py)."""
    _refuse_special(os.stat(path).st_mode, os.fspath(path), expected)


def open_input(path: str | os.PathLike, expected: str, **text: str | None) -> io.IOBase:
    """``open(path, "rb")`` (with ``text``'s encoding and newline: ``open(path, "r", ...)``) of a
    regular file only; ``expected`` says what the file should be, for the message of
    :class:`NotARegularFile`. Refused by :func:`check_input` before it is opened, and again
    after, on the file opened without blocking (had the path been swapped for a FIFO
    between the two, opening it the plain way would wait for a writer)."""
    check_input(path, expected)
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    try:
        _refuse_special(os.fstat(fd).st_mode, os.fspath(path), expected)
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        return os.fdopen(fd, "r" if text else "rb", **text)
    except BaseException:
        os.close(fd)
        raise


# --------------------------------------------------------------------------- #
# atomic writes
# --------------------------------------------------------------------------- #
def _fsync_dir(directory: Path) -> None:
    """Make a rename in ``directory`` durable (best effort: not all OSes allow it)."""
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
def _atomic_path(path: str | os.PathLike, suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success fsync it and move it onto ``path``.

    The caller writes the complete file to the yielded path (by any means, e.g.
    meshio). ``suffix`` ends the temporary name, for writers that pick the
    format from it.
    """
    target = Path(path)
    fd, tmp_name = tempfile.mkstemp(
        dir=target.parent, prefix=f".{target.name}{TMP_MARKER}", suffix=suffix
    )
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_UMASK)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    _fsync_dir(target.parent)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Replace the file at ``path`` by ``data``, atomically (see the module docstring)."""
    with _atomic_path(path) as tmp, open(tmp, "wb") as f:
        f.write(data)
        f.flush()


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Replace the file at ``path`` by ``text`` (UTF-8, ``\\n`` line ends), atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))


# --------------------------------------------------------------------------- #
# CSV time series
# --------------------------------------------------------------------------- #
def _format_value(value: object) -> str:
    """An int as an int; a float as ``repr``: the shortest string that reads back
    bit-for-bit (at most 17 significant digits, i.e. ``%.17g`` precision) and that
    always looks like a float (``1.0``, ``1e+16``, ``nan``), so an integral float
    column is not read back as ints."""
    if isinstance(value, (bool, np.bool_)):
        return str(int(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    raise TypeError(f"series values must be int or float, got {type(value).__name__}: {value!r}")


class SeriesWriter:
    """A CSV time series: one header line, one row per :meth:`append`.

    The whole file is rewritten atomically by :meth:`flush` (rows are kept
    formatted in memory, so a flush only joins strings). :meth:`append` flushes
    by itself when at least ``flush_seconds`` of wall time (s) have passed since
    the last flush; :meth:`close` flushes. Creating a writer writes the header
    at once (replacing any file at ``path``); use :meth:`open_existing` to
    continue a series on restart.
    """

    def __init__(self, path: str | os.PathLike, columns: list[str], flush_seconds: float = 2.0):
        columns = list(columns)
        if not columns or len(set(columns)) != len(columns):
            raise ValueError(f"columns must be non-empty and unique, got {columns!r}")
        bad = [c for c in columns if not c or any(ch in c for ch in ',"\n\r')]
        if bad:
            raise ValueError(f"column names must be non-empty without , \" or newlines: {bad!r}")
        self.path = Path(path)
        self.columns = columns
        self.flush_seconds = float(flush_seconds)
        self._lines: list[str] = []
        self._last_flush = time.monotonic()
        self.flush()

    @classmethod
    def open_existing(cls, path: str | os.PathLike, flush_seconds: float = 2.0) -> SeriesWriter:
        """Continue the series in ``path``: its columns and rows are kept, new rows follow."""
        path = Path(path)
        header, lines = _read_csv_lines(path)
        self = cls.__new__(cls)
        self.path, self.columns, self.flush_seconds = path, header, float(flush_seconds)
        self._lines = [line + "\n" for line in lines]
        self._last_flush = time.monotonic()
        return self

    def __len__(self) -> int:
        return len(self._lines)

    def append(self, row: Mapping[str, float | int]) -> None:
        """Add one row; its keys must be exactly the columns (ValueError names the difference)."""
        missing = [c for c in self.columns if c not in row]
        extra = [k for k in row if k not in self.columns]
        if missing or extra:
            raise ValueError(
                f"series row for {self.path.name} does not match its columns: "
                f"missing {missing}, unexpected {extra}"
            )
        self._lines.append(",".join(_format_value(row[c]) for c in self.columns) + "\n")
        if time.monotonic() - self._last_flush >= self.flush_seconds:
            self.flush()

    def drop_rows_after(self, column: str, value: float) -> None:
        """Remove the rows whose ``column`` exceeds ``value`` (on restart from an
        earlier checkpoint, so replayed steps are not recorded twice). Not flushed."""
        self.drop_rows_where(column, lambda x: x > value)

    def drop_rows_where(self, column: str, drop: Callable[[float], bool]) -> None:
        """Remove the rows for which ``drop(value of column)`` holds. Not flushed."""
        i = self.columns.index(column)
        self._lines = [line for line in self._lines if not drop(float(line.split(",")[i]))]

    def values(self, column: str) -> list[float]:
        """The ``column`` of every row, in order."""
        i = self.columns.index(column)
        return [float(line.split(",")[i]) for line in self._lines]

    def last_value(self, column: str) -> float | None:
        """The ``column`` of the last row (None if there is no row)."""
        if not self._lines:
            return None
        return float(self._lines[-1].split(",")[self.columns.index(column)])

    def flush(self) -> None:
        """Rewrite the whole file (header + all rows) atomically."""
        atomic_write_text(self.path, ",".join(self.columns) + "\n" + "".join(self._lines))
        self._last_flush = time.monotonic()

    def close(self) -> None:
        self.flush()

    def __enter__(self) -> SeriesWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_table_csv(path: str | os.PathLike, columns: list[str], rows: list[list]) -> None:
    """Write a whole CSV table (one header line, then ``rows``) atomically.

    Cells are formatted like the series (ints as ints, floats as their
    shortest exact ``repr``); strings are written as they are and must not
    hold ``,``, ``"`` or a line break (ValueError).
    """
    lines = [",".join(columns)]
    for row in rows:
        if len(row) != len(columns):
            raise ValueError(f"row for {Path(path).name} has {len(row)} cells, the header has {len(columns)}: {row!r}")
        cells = []
        for value in row:
            if isinstance(value, str):
                if any(ch in value for ch in ',"\n\r'):
                    raise ValueError(f"text cells must not hold , \" or newlines: {value!r}")
                cells.append(value)
            else:
                cells.append(_format_value(value))
        lines.append(",".join(cells))
    atomic_write_text(path, "\n".join(lines) + "\n")


def _read_csv_lines(path: Path) -> tuple[list[str], list[str]]:
    """Header fields and the raw data lines of a series file; OutputError if unreadable."""
    try:
        with open_input(path, "a softgrain time series (CSV)", encoding="utf-8") as f:
            text = f.read()
    except OSError as e:
        raise OutputError(f"cannot read time series {path}: {e.strerror or e}") from e
    except UnicodeDecodeError as e:
        raise OutputError(f"time series {path} is not UTF-8 text ({e.reason} at byte {e.start}): not a series") from None
    lines = text.splitlines()
    if not lines or not lines[0].strip():
        raise OutputError(f"time series {path} is empty (no header line)")
    if not text.endswith("\n"):
        # softgrain ends every row with a line break: this one was cut, maybe in the middle of a number
        raise OutputError(
            f"time series {path}, line {len(lines)}: cut short (the file does not end with a line break), "
            "so it was truncated; remove that line to use the rows before it"
        )
    header = lines[0].split(",")
    rows = [line for line in lines[1:] if line.strip()]
    for k, line in enumerate(rows, start=2):
        if line.count(",") != len(header) - 1:
            raise OutputError(
                f"time series {path}, line {k}: {line.count(',') + 1} fields, "
                f"header has {len(header)}"
            )
    return header, rows


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_series(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a series CSV: one array per column, in file order.

    A column whose every value is an integer literal comes back as int64, any
    other as float64 (empty columns as float64). OutputError if the file is
    missing or malformed.
    """
    path = Path(path)
    header, rows = _read_csv_lines(path)
    cells = list(csv.reader(io.StringIO("\n".join(rows)))) if rows else []
    out: dict[str, np.ndarray] = {}
    for j, name in enumerate(header):
        values = [r[j] for r in cells]
        if values and all(_INT_RE.match(v) for v in values):
            out[name] = np.array([int(v) for v in values], dtype=np.int64)
        else:
            try:
                out[name] = np.array([float(v) for v in values], dtype=np.float64)
            except ValueError:
                k, bad = next((k, v) for k, v in enumerate(values, start=2) if not _is_number(v))
                raise OutputError(f"time series {path}, line {k}, column {name!r}: {bad!r} is not a number, as every "
                                  "value of a series is (was the file edited?)") from None  # fmt: skip
    return out


# --------------------------------------------------------------------------- #
# ParaView: material points as .vtu, time collection as .pvd
# --------------------------------------------------------------------------- #
def _pad_point_array(name: str, a: np.ndarray, n: int) -> np.ndarray:
    """Shape a point-data array for VTK: scalars (N,), vectors (N,3), tensors (N,9)."""
    a = np.asarray(a)
    if a.shape[:1] != (n,):
        raise ValueError(f"point data {name!r} has shape {a.shape}, expected first axis {n}")
    if a.ndim == 2 and a.shape[1] == 2:  # 2D vector -> z = 0
        a = np.concatenate([a, np.zeros((n, 1), a.dtype)], axis=1)
    elif a.ndim == 3 and a.shape[1:] == (2, 2):  # 2x2 tensor -> 3x3, zeros elsewhere
        t = np.zeros((n, 3, 3), a.dtype)
        t[:, :2, :2] = a
        a = t
    if a.ndim == 3:
        if a.shape[1:] != (3, 3):
            raise ValueError(f"point data {name!r}: tensors must be 2x2 or 3x3, got {a.shape[1:]}")
        a = a.reshape(n, 9)  # row-major: xx xy xz yx yy yz zx zy zz
    elif a.ndim > 3:
        raise ValueError(f"point data {name!r} has unsupported shape {a.shape}")
    return np.ascontiguousarray(a)


def write_points_vtu(
    path: str | os.PathLike, points: np.ndarray, point_data: Mapping[str, np.ndarray]
) -> None:
    """Write material points as a VTK XML UnstructuredGrid (.vtu) of VTK_VERTEX cells.

    ``points`` (N, 2) in m, padded to z = 0. ``point_data`` maps names to arrays
    with first axis N: scalars (N,), 2D vectors (N, 2) padded to (N, 3), other
    (N, k) as k components, and 2×2 / 3×3 tensors (N, 2, 2) / (N, 3, 3) written as
    9 components in row-major order (2×2 padded with zeros). zlib-compressed
    binary (meshio), written atomically.
    """
    import meshio

    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"points must have shape (N, 2), got {pts.shape}")
    n = len(pts)
    pts3 = np.concatenate([pts, np.zeros((n, 1))], axis=1)
    data = {name: _pad_point_array(name, a, n) for name, a in point_data.items()}
    mesh = meshio.Mesh(pts3, [("vertex", np.arange(n).reshape(n, 1))], point_data=data)
    with _atomic_path(path, suffix=".vtu") as tmp:
        meshio.write(tmp, mesh, file_format="vtu")


class PvdSeries:
    """A ParaView collection (.pvd) listing .vtu frames with their times.

    :meth:`add` appends a ``DataSet`` entry (file name relative to the .pvd's
    directory) and rewrites the collection atomically, so the .pvd is always
    valid and ParaView can open a running simulation.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.entries: list[tuple[float, str]] = []

    @classmethod
    def open_existing(cls, path: str | os.PathLike) -> PvdSeries:
        """Continue the collection in ``path`` (on restart)."""
        self = cls(path)
        try:
            root = ET.parse(self.path).getroot()
        except (OSError, ET.ParseError) as e:
            raise OutputError(f"cannot read ParaView collection {self.path}: {e}") from e
        for ds in root.iter("DataSet"):
            try:
                self.entries.append((float(ds.get("timestep", "nan")), ds.get("file", "")))
            except ValueError:
                raise OutputError(f"cannot read ParaView collection {self.path}: the DataSet of {ds.get('file')!r} "
                                  f"has timestep={ds.get('timestep')!r}, not a number (was the file edited?)") from None
        return self

    def add(self, time: float, vtu_path: str | os.PathLike) -> None:
        """Register frame ``vtu_path`` at ``time`` (s) and rewrite the .pvd."""
        rel = os.path.relpath(Path(vtu_path).absolute(), self.path.absolute().parent)
        self.entries.append((float(time), Path(rel).as_posix()))
        self.write()

    def write(self) -> None:
        root = ET.Element(
            "VTKFile", type="Collection", version="0.1", byte_order="LittleEndian"
        )
        coll = ET.SubElement(root, "Collection")
        for t, f in self.entries:
            ET.SubElement(coll, "DataSet", timestep=repr(t), group="", part="0", file=f)
        ET.indent(root)
        atomic_write_bytes(self.path, ET.tostring(root, encoding="utf-8", xml_declaration=True))


# --------------------------------------------------------------------------- #
# output directory
# --------------------------------------------------------------------------- #
#: What softgrain writes into a run directory; only these are removed on overwrite.
OWN_OUTPUTS = (
    "series.csv",
    "scenario.toml",
    "points.pvd",
    "checkpoint*.h5",
    "fig7_force_displacement.png",
    "fig9_stress_strain.png",
    "fig1[0-5]_*.png",
    "analysis.json",
    f".*{TMP_MARKER}*",
)
#: softgrain's directories in a run directory and the names of the files it writes there
#: (`observers.ParaviewFrames`, `observers.ContactNetwork`); other files in them are the user's.
OWN_DIRS = {"frames": re.compile(r"points_\d+\.vtu"), "contacts": re.compile(r"contacts_\d+\.csv")}

#: The file by which a run holds its directory (`hold_output_dir`).
LOCK = ".softgrain.lock"


class DirectoryLock:
    """A run directory held by this process: :data:`LOCK` in it, created exclusively
    (``O_CREAT | O_EXCL``) and holding this process's pid and host, until :meth:`release`."""

    def __init__(self, directory: Path, created: bool):
        self.directory, self.created, self.held = directory, created, True

    @property
    def path(self) -> Path:
        return self.directory / LOCK

    def release(self) -> None:
        """Remove the lock file, and the directory if the lock made it and it is empty."""
        if not self.held:
            return
        self.held = False
        with contextlib.suppress(OSError):
            self.path.unlink()
        if self.created:
            with contextlib.suppress(OSError):
                self.directory.rmdir()


def _holder(lock: Path) -> tuple[int, str] | None:
    """(pid, host) written in a lock file, or None if it cannot be read as such."""
    try:
        with open_input(lock, "a softgrain lock file", encoding="utf-8") as f:
            pid, host = f.read(4096).split()[:2]
        return int(pid), host
    except (OSError, ValueError, UnicodeDecodeError):
        return None


def _is_running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def _live_holder(lock: Path) -> str | None:
    """The run holding ``lock``, as the messages name it ("process PID on HOST"), or None when
    it has gone: its pid no longer runs on this host (a killed run's stale lock). A lock of
    another host cannot be checked from here, and one that cannot be read may be a run's being
    written: both count as held."""
    holder = _holder(lock)
    if holder is None:
        return "a run whose lock cannot be read"
    pid, host = holder
    if host == socket.gethostname() and not _is_running(pid):
        return None
    return f"process {pid} on {host}"


def check_not_held(path: str | os.PathLike) -> None:
    """OutputError if a running softgrain run holds the run directory ``path``
    (`hold_output_dir`): its series and frames are still being written, and it ends where
    its stops say, not where its outputs end now. A stale lock is left where it is."""
    lock = Path(path) / LOCK
    who = _live_holder(lock) if lock.is_file() else None
    if who is not None:
        raise OutputError(
            f"run directory {Path(path)} is in use by a softgrain run that has not ended ({who}, {lock}): "
            f"its outputs are still being written; read them once it ends; if no run is using it, remove {lock}"
        )


def hold_output_dir(path: str | os.PathLike) -> DirectoryLock:
    """Hold the run directory ``path`` (created if missing) for this run, before anything
    is written there, so that two runs never write into one directory. A lock whose run has
    gone (its pid no longer runs on this host: a killed run) is taken over; one held by a
    running process, or by another host (which cannot be checked from here), is refused
    with an OutputError that names the holder and says how to free it."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputError(f"output path {p} exists and is not a directory; choose another path")
    created = not p.exists()
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"cannot create or write output directory {p}: {e.strerror or e}") from e
    lock, here = p / LOCK, socket.gethostname()
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            who = _live_holder(lock)
            if who is None:
                with contextlib.suppress(FileNotFoundError):
                    lock.unlink()  # the stale lock of a killed run on this host
                continue
            raise OutputError(
                f"output directory {p} is in use by another softgrain run ({who}, {lock}); wait for it to "
                f"end or choose another directory; if no run is using it, remove {lock}"
            ) from None
        except OSError as e:
            if created:
                with contextlib.suppress(OSError):
                    p.rmdir()
            raise OutputError(f"cannot create or write output directory {p}: {e.strerror or e}") from e
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(f"{os.getpid()} {here}\n")
        return DirectoryLock(p, created)
    raise OutputError(f"output directory {p}: its lock {lock} keeps coming back; is another run starting there?")


def remove_temporaries(run: Path) -> list[Path]:
    """Remove the temporary files a killed run left in its directory ``run`` and in its
    ``frames/`` and ``contacts/`` (the names :func:`_atomic_path` gives, which carry
    :data:`TMP_MARKER`), before a restart writes there again; returns them."""
    removed = []
    for d in (run, *(run / name for name in OWN_DIRS)):
        for tmp in sorted(d.glob(f".*{TMP_MARKER}*")) if d.is_dir() else ():
            if tmp.is_file():
                tmp.unlink()
                removed.append(tmp)
    return removed


def prepare_output_dir(path: str | os.PathLike, overwrite: bool) -> Path:
    """Create (or reuse) the run directory ``path`` and return it.

    An existing directory holding anything but :data:`LOCK` is refused unless
    ``overwrite``; then only softgrain's own outputs are removed (:data:`OWN_OUTPUTS`,
    and in :data:`OWN_DIRS` the files softgrain names there, each directory going only
    if that leaves it empty), and any other file is left alone. OutputError, naming the
    path and the OS reason, if the directory cannot be created or written.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputError(f"output path {p} exists and is not a directory; choose another path")
    if p.is_dir() and any(e.name != LOCK for e in p.iterdir()):
        if not overwrite:
            raise OutputError(
                f"output directory {p} already exists and is not empty; "
                "pass --overwrite to replace softgrain's outputs in it, or choose another path"
            )
        check_own_names(p)  # before anything is removed
        try:
            _remove_own_outputs(p)
        except OSError as e:
            raise OutputError(f"cannot remove old outputs in {p}: {e.strerror or e}") from e
    created = not p.exists()
    try:
        p.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=p, prefix=TMP_MARKER):
            pass
    except OSError as e:
        if created:  # leave nothing behind: the directory made here goes again
            with contextlib.suppress(OSError):
                p.rmdir()
        raise OutputError(f"cannot create or write output directory {p}: {e.strerror or e}") from e
    return p


def check_own_names(p: Path) -> None:
    """OutputError if the run directory ``p`` holds, under a name softgrain writes, something it
    cannot write there without removing what is not its own: ``frames`` or ``contacts`` that is
    not a directory, or a ``series.csv``... (:data:`OWN_OUTPUTS`) that is a directory, a FIFO or a
    device. Making ``frames/`` there was a FileExistsError traceback after the first files were
    written."""
    for name in OWN_DIRS:
        d = p / name
        if os.path.lexists(d) and not d.is_dir():
            what = special_kind(d) or ("a symbolic link to nothing" if d.is_symlink() else "a file")
            raise OutputError(f"output directory {p} holds {d}, which is {what}, not a directory: softgrain writes "
                              f"its {name}/ there; move it away, or choose another directory")  # fmt: skip
    for pattern in OWN_OUTPUTS:
        for f in p.glob(pattern):
            if not (f.is_file() or f.is_symlink()):
                what = special_kind(f) or "a directory"
                raise OutputError(f"output directory {p} holds {f}, which is {what}, not a regular file: softgrain "
                                  f"writes its own {f.name} there; move it away, or choose another directory")  # fmt: skip


def _remove_own_outputs(p: Path) -> None:
    for pattern in OWN_OUTPUTS:
        for f in p.glob(pattern):
            if f.is_file() or f.is_symlink():
                f.unlink()
    for name, own in OWN_DIRS.items():
        d = p / name
        if not d.is_dir() or d.is_symlink():
            continue
        for f in d.iterdir():
            if (own.fullmatch(f.name) or TMP_MARKER in f.name) and (f.is_file() or f.is_symlink()):
                f.unlink()
        with contextlib.suppress(OSError):  # not empty: the user's files stay, and so does it
            d.rmdir()
