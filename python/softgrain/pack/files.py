"""The files of a packing: the CSV a scenario's ``[packing] file`` reads and its sidecar JSON,
each written atomically (the contract: :mod:`softgrain.pack`)."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from ..errors import OutputError
from ..io import atomic_write_text
from .protocol import Packing

def sidecar_path(path: str | os.PathLike) -> Path:
    """The sidecar JSON of the packing file ``path``: same stem, ``.json``."""
    return Path(path).with_suffix(".json")


def check_output(path: str | os.PathLike, overwrite: bool) -> tuple[Path, Path]:
    """The CSV and sidecar paths, checked before any work.

    OutputError if the CSV would be its own sidecar, the directory is
    missing, a target is a directory, or a target exists and not ``overwrite``.
    """
    csv_path = Path(path)
    json_path = sidecar_path(csv_path)
    if csv_path.suffix.lower() == ".json" or json_path == csv_path:
        raise OutputError(f"packing file {csv_path} would be its own sidecar {json_path}; give a .csv path")
    parent = csv_path.parent
    if not parent.is_dir():
        raise OutputError(f"cannot write {csv_path}: the directory {parent} does not exist")
    for p in (csv_path, json_path):
        if p.is_dir():
            raise OutputError(f"output path {p} is a directory; give a file path")
        if p.exists() and not overwrite:
            raise OutputError(f"output file {p} already exists; pass --overwrite (overwrite=True) to replace it, "
                              "or choose another path")  # fmt: skip
    return csv_path, json_path


def write_packing(packing: Packing, path: str | os.PathLike, overwrite: bool = False) -> tuple[Path, Path]:
    """Write the packing CSV at ``path`` and its sidecar JSON, each atomically; return both paths.

    The JSON is written first and names the CSV and its SHA-256, so a pair
    left mixed by a crash between the two writes is detectable. OutputError
    if a file exists and not ``overwrite``, or cannot be written.
    """
    csv_path, json_path = check_output(path, overwrite)
    text = packing.csv_text()
    meta = packing.metadata()
    meta["csv"] = csv_path.name
    meta["csv_sha256"] = hashlib.sha256(text.encode("utf-8")).hexdigest()
    try:
        atomic_write_text(json_path, json.dumps(meta, indent=2, allow_nan=False) + "\n")
        atomic_write_text(csv_path, text)
    except OSError as e:
        raise OutputError(f"cannot write the packing {csv_path}: {e.strerror or e}") from e
    return csv_path, json_path
