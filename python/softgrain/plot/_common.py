"""What the figures of :mod:`softgrain.plot` share: the logger, writing a PNG, the runs that
have a figure's columns, the figure directory."""

from __future__ import annotations

import io
import logging
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from softgrain.errors import OutputError
from softgrain.io import atomic_write_bytes

#: One logger for every figure (``softgrain.plot``), whichever module draws it.
log = logging.getLogger("softgrain.plot")


def save(fig: Figure, path: Path) -> Path:
    """Write ``fig`` as the PNG ``path``, atomically; OutputError naming it if it cannot be (a
    directory of that name: was an IsADirectoryError traceback)."""
    buf = io.BytesIO()
    FigureCanvasAgg(fig)
    fig.savefig(buf, format="png", dpi=150)
    try:
        atomic_write_bytes(path, buf.getvalue())
    except OSError as e:
        raise OutputError(f"cannot write figure {path}: {e.strerror or e}") from None
    return path


def with_columns(runs: list, columns: tuple[str, ...], figure: str) -> list:
    """The runs (single-grain or compaction) whose series has every column; the others are logged."""
    ok = []
    for run in runs:
        missing = [c for c in columns if c not in run.series]
        if missing:
            log.warning("%s: run %s lacks columns %s; left out", figure, run.path, missing)
        else:
            ok.append(run)
    if not ok:
        log.warning("%s skipped: no run has the columns %s", figure, list(columns))
    return ok


def make_dir(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"cannot create figure directory {out}: {e.strerror or e}") from e
