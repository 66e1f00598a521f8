"""Checkpoints: everything a run needs to continue, in one HDF5 file.

A checkpoint holds the *global* state of a run, independent of how it was
computed (one process now, several MPI ranks later: they gather on writing
and share out on reading; the file does not record a rank count). Format
version 3, as HDF5 paths (``@`` marks an attribute)::

    /@format              "softgrain-checkpoint"
    /@format_version      3
    /@softgrain_version   the version that wrote it
    /@layout              "global": every array holds all grains, in grain order
    /@step, /@time        the step count and time (s) of the state (as in model/)
    /@sha256              SHA-256 of everything else (see _digest): a changed byte is found
    /scenario             the resolved scenario as TOML text (as the run's scenario.toml)
    /model@time, @step, @dt
    /model/points_per_grain  (G,) int64: how the point arrays split into grains
    /model/x, /model/v       (N, 2) float64: positions (m) and velocities (m/s)
    /model/B                 (N, 2, 2) float64: affine velocities (m²/s, APIC; zero under
                             FLIP). Absent in checkpoints of softgrain before APIC, whose
                             runs were all FLIP: read as zero
    /model/F                 (N, 3, 3) float64: deformation gradients
    /model/contacts          (M, 17) float64: the last step's contact nodes (the warm
                             start), one record a row; @fields names the columns
                             (CONTACT_FIELDS, the core's record: crates/core/src/state.rs).
                             Format version 2 had no ``point_grain`` column (a point
                             contact was a wall's, at a point of α then): read as α
                             where ``point`` is not −1, else −1. Format version 1 had
                             neither (no contact was held at a point then): both read as −1
    /reference/initial_positions (N, 2), /reference/mass (N,): the model the scenario
                             builds at t = 0 (the ``displacement`` field's origin; and a
                             check that the scenario still builds the same points)
    /loop@last_row_step      step of the last series row written before the checkpoint
    /loop@wall_seconds       wall-clock seconds spent stepping, over all parts of the run
    /loop/last_report@...    the last step's report (Newton and contact iterations,
                             contact counts) and /loop/last_report/wall_forces (W, 2)
    /loop/time_step@dt, @last, @streak, @retries, @grow_after, @stable, @stable_scale
                             the adaptive Δt (:mod:`softgrain.timestep`): the next
                             attempt's Δt, the last step's, the steps since the last
                             change, the retries so far, the steps growth waits
                             for, the rotation limit and its scale (and the run's
                             limits). Absent in checkpoints of
                             softgrain before adaptive Δt, whose runs kept time.dt:
                             such a checkpoint continues as if just started at time.dt
    /loop/progress@best, @step, @time
                             the best progress so far (:class:`softgrain.stops.ProgressWatch`):
                             the largest fraction done over the stop conditions, and the step
                             and time it was reached at. Absent in checkpoints of softgrain
                             before it: such a run watches its progress afresh
    /observers/<name>@...    state of the output writers (e.g. the last frame step)
    /random@generator        "none": softgrain draws no random numbers yet; a future
                             generator's state goes in this group

Files are written atomically (temporary file in the same directory, fsync,
rename; :mod:`softgrain.io`): a crash while writing leaves the previous
checkpoint intact. Every problem reading one is a :class:`CheckpointError`
naming the file.
"""

from __future__ import annotations

import hashlib
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import _native
from .config import Scenario, grain_tables, load_scenario
from .errors import CheckpointError, OutputError, ScenarioError
from .io import NotARegularFile, _atomic_path, check_input
from .model import REPORT_COUNTS

FORMAT = "softgrain-checkpoint"
FORMAT_VERSION = 3
#: The versions this softgrain reads: 2 is 3's without the contacts' ``point_grain`` column,
#: 1 is 2's without their ``point`` column.
READS = (1, 2, 3)

#: Columns of ``/model/contacts``: the core's contact record (``crates/core/src/state.rs``).
CONTACT_FIELDS = tuple(_native.contact_fields())

#: Counts of the step report kept in ``/loop/last_report``: the core's (``model.REPORT_COUNTS``)
#: but ``contact_nodes``, the size of the contact problem, which no series column reads.
KEPT_COUNTS = tuple(k for k in REPORT_COUNTS if k != "contact_nodes")

RANDOM_NOTE = (
    "softgrain draws no random numbers (format version 3): nothing to restore. "
    "A later version that does stores its generator state in this group."
)


def softgrain_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("softgrain")
    except PackageNotFoundError:
        return "unknown"


# --------------------------------------------------------------------------- #
# the file as a flat dict: "group/dataset" -> array or str, "path@attribute" -> scalar or str
# --------------------------------------------------------------------------- #
def _canonical(value: Any) -> Any:
    if isinstance(value, str):
        return value
    if isinstance(value, (bool, np.bool_)):
        raise TypeError("checkpoint values must not be booleans")
    if isinstance(value, (int, np.integer)):
        return np.int64(value)
    if isinstance(value, (float, np.floating)):
        return np.float64(value)
    return np.ascontiguousarray(value)


def _digest(tree: dict[str, Any]) -> str:
    """SHA-256 of every entry but ``@sha256``: name, type, shape and bytes, in name order."""
    h = hashlib.sha256()
    for key in sorted(tree):
        if key == "@sha256":
            continue
        value = tree[key]
        if isinstance(value, str):
            head, data = b"str", value.encode("utf-8")
        else:
            a = np.ascontiguousarray(value)
            head, data = f"{a.dtype.str}{a.shape}".encode(), a.tobytes()
        for part in (key.encode("utf-8"), head, data):
            h.update(len(part).to_bytes(8, "little"))
            h.update(part)
    return h.hexdigest()


def write_tree(path: str | os.PathLike, tree: dict[str, Any]) -> None:
    """Write a flat tree as HDF5, with its ``@sha256``, atomically."""
    import h5py

    tree = {k: _canonical(v) for k, v in tree.items() if k != "@sha256"}
    tree["@sha256"] = _digest(tree)
    datasets = {k: v for k, v in tree.items() if "@" not in k}
    attributes = {k: v for k, v in tree.items() if "@" in k}
    path = Path(path)
    try:
        with _atomic_path(path, suffix=".h5") as tmp:
            with h5py.File(tmp, "w", libver="latest") as f:
                for key, value in datasets.items():
                    if isinstance(value, str):
                        f.create_dataset(key, data=value, dtype=h5py.string_dtype())
                    else:
                        f.create_dataset(key, data=value)
                for key, value in attributes.items():
                    where, name = key.rsplit("@", 1)
                    obj = f if not where else f[where] if where in f else f.require_group(where)
                    obj.attrs[name] = value
    except OSError as e:
        raise OutputError(f"cannot write checkpoint {path}: {e.strerror or e}") from e


def read_tree(path: str | os.PathLike) -> dict[str, Any]:
    """Every dataset and attribute of an HDF5 file as a flat tree; CheckpointError if unreadable."""
    import h5py

    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"checkpoint {path}: no such file")
    if path.is_dir():
        raise CheckpointError(f"checkpoint {path}: is a directory, not a checkpoint file")
    try:
        check_input(path, "a softgrain checkpoint (HDF5)")  # h5py would wait for a FIFO's writer
    except OSError as e:
        raise CheckpointError(f"checkpoint {path}: {'is ' * isinstance(e, NotARegularFile)}{e.strerror or e}") from None
    try:
        is_hdf5 = h5py.is_hdf5(path)
    except OSError as e:
        raise CheckpointError(f"checkpoint {path}: cannot read the file: {e.strerror or e}") from e
    if not is_hdf5:
        raise CheckpointError(f"checkpoint {path}: not an HDF5 file (a softgrain checkpoint is HDF5; is it corrupt?)")
    tree: dict[str, Any] = {}

    def attrs(prefix: str, obj: Any) -> None:
        for name, value in obj.attrs.items():
            tree[f"{prefix}@{name}"] = value if isinstance(value, str) else _canonical(value)

    def visit(name: str, obj: Any) -> None:
        attrs(name, obj)
        if isinstance(obj, h5py.Dataset):
            tree[name] = obj.asstr()[()] if h5py.check_string_dtype(obj.dtype) else np.asarray(obj[()])

    try:
        with h5py.File(path, "r") as f:
            attrs("", f)
            f.visititems(visit)
    except Exception as e:  # h5py reports truncation and corruption as OSError, KeyError, RuntimeError...
        raise CheckpointError(f"checkpoint {path}: cannot be read as HDF5 (truncated or corrupt?): {e}") from e
    return tree


# --------------------------------------------------------------------------- #
# a simulation's checkpoint
# --------------------------------------------------------------------------- #
@dataclass
class Checkpoint:
    """The content of a checkpoint file, checked (see :func:`read_checkpoint`)."""

    path: Path
    scenario: Scenario
    scenario_toml: str
    softgrain_version: str
    dt: float
    state: dict  # the model's restore(): time, step, points_per_grain, x, v (N, 2), B, F, contacts
    initial_positions: np.ndarray
    mass: np.ndarray
    last_report: dict
    last_row_step: int
    wall_seconds: float
    observers: dict[str, dict] = field(default_factory=dict)
    time_step: dict | None = None  # TimeStep.state(), None in checkpoints from before adaptive Δt
    progress_watch: dict | None = None  # ProgressWatch.state(), None in checkpoints from before it

    @property
    def step(self) -> int:
        return int(self.state["step"])

    @property
    def time(self) -> float:
        return float(self.state["time"])


def snapshot(sim: Any, observers: Any = ()) -> dict[str, Any]:
    """The flat tree of a simulation (a :class:`~softgrain.simulation.Simulation`) and of the
    observers that have a ``checkpoint_name`` and ``checkpoint_state()``."""
    st = sim.model.state()
    n = len(st["x"]) // 2
    tree: dict[str, Any] = {
        "@format": FORMAT,
        "@format_version": FORMAT_VERSION,
        "@softgrain_version": softgrain_version(),
        "@layout": "global",
        "@step": int(st["step"]),
        "@time": float(st["time"]),
        "scenario": sim.scenario_toml,
        "model@time": float(st["time"]),
        "model@step": int(st["step"]),
        "model@dt": float(sim.scenario.time.dt),
        "model/points_per_grain": np.asarray(st["points_per_grain"], dtype=np.int64),
        "model/x": np.asarray(st["x"]).reshape(n, 2),
        "model/v": np.asarray(st["v"]).reshape(n, 2),
        "model/B": np.asarray(st["B"]).reshape(n, 2, 2),
        "model/F": np.asarray(st["F"]).reshape(n, 3, 3),
        "model/contacts": np.asarray(st["contacts"]).reshape(-1, len(CONTACT_FIELDS)),
        "model/contacts@fields": ",".join(CONTACT_FIELDS),
        "reference/initial_positions": np.asarray(sim.initial_positions),
        "reference/mass": np.asarray(sim.initial_mass),
        "loop@last_row_step": int(sim.last_row_step),
        "loop@wall_seconds": float(sim.wall_seconds),
        "loop/last_report/wall_forces": np.asarray(sim.last_report["wall_forces"], dtype=np.float64).reshape(-1, 2),
        "random@generator": "none",
        "random@note": RANDOM_NOTE,
    }
    for k in KEPT_COUNTS:
        tree[f"loop/last_report@{k}"] = int(sim.last_report[k])
    for k, v in sim.time_step.state().items():
        tree[f"loop/time_step@{k}"] = v
    for k, v in sim.progress_watch.state().items():
        tree[f"loop/progress@{k}"] = v
    for obs in observers:
        name = getattr(obs, "checkpoint_name", None)
        if name is None:
            continue
        state = obs.checkpoint_state()
        tree[f"observers/{name}@observer"] = type(obs).__name__
        for k, v in state.items():
            tree[f"observers/{name}@{k}"] = v
    return tree


def write_checkpoint(path: str | os.PathLike, sim: Any, observers: Any = ()) -> None:
    """Write the checkpoint of ``sim`` (and its observers' state) to ``path``, atomically."""
    write_tree(path, snapshot(sim, observers))


def _require(tree: dict, path: Path, key: str, kind: type | tuple) -> Any:
    if key not in tree:
        raise CheckpointError(f"checkpoint {path}: malformed: '{key}' is missing")
    value = tree[key]
    ok = isinstance(value, str) if kind is str else not isinstance(value, str) and np.asarray(value).dtype.kind in kind
    if not ok:
        raise CheckpointError(f"checkpoint {path}: malformed: '{key}' has the wrong type ({type(value).__name__})")
    return value


def _contacts_of_version(version: int, contacts: np.ndarray) -> np.ndarray:
    """The contact records of a checkpoint of format ``version`` with the columns of
    :data:`CONTACT_FIELDS` (a table of another width is left for the shape check)."""
    missing = {1: 2, 2: 1}.get(version, 0)
    if not missing or contacts.ndim != 2 or contacts.shape[1] != len(CONTACT_FIELDS) - missing:
        return contacts
    if version == 1:  # no point contacts then
        contacts = np.column_stack([contacts, np.full(len(contacts), -1.0)])
    point, alpha = contacts[:, CONTACT_FIELDS.index("point")], contacts[:, CONTACT_FIELDS.index("alpha")]
    return np.column_stack([contacts, np.where(point == -1.0, -1.0, alpha)])  # a wall's points were α's


def read_checkpoint(path: str | os.PathLike) -> Checkpoint:
    """Read and check a checkpoint: an HDF5 file, a softgrain checkpoint of a format
    version in :data:`READS`, its checksum, every entry present with consistent shapes, and a valid scenario.
    Raises :class:`CheckpointError` naming the file and the problem. Whether the scenario
    still builds the same model is checked by :meth:`Simulation.restore`."""
    path = Path(path)
    tree = read_tree(path)
    fmt = tree.get("@format")
    if fmt != FORMAT:
        raise CheckpointError(
            f"checkpoint {path}: not a softgrain checkpoint (its 'format' attribute is {fmt!r}, expected {FORMAT!r})"
        )
    version = tree.get("@format_version")
    writer = tree.get("@softgrain_version", "unknown")
    if isinstance(version, str) or version is None or np.asarray(version).dtype.kind not in "iu":
        raise CheckpointError(f"checkpoint {path}: malformed: no integer 'format_version' attribute")
    if int(version) not in READS:
        raise CheckpointError(
            f"checkpoint {path}: format version {int(version)} (written by softgrain {writer}); "
            f"this softgrain ({softgrain_version()}) reads format versions {', '.join(map(str, READS))} only"
        )
    stored = tree.get("@sha256")
    if not isinstance(stored, str) or stored != _digest(tree):
        raise CheckpointError(
            f"checkpoint {path}: checksum mismatch: the file is corrupt, or was changed outside softgrain"
        )
    toml = _require(tree, path, "scenario", str)
    try:
        scenario = load_scenario(grain_tables.loads(toml))  # 10^6 grains: 5 s, through tomllib 50 s
    except (tomllib.TOMLDecodeError, ValueError) as e:  # ValueError: an integer of more than 4300 digits
        raise CheckpointError(f"checkpoint {path}: its scenario is not valid TOML: {e}") from None
    except ScenarioError as e:
        raise CheckpointError(f"checkpoint {path}: its scenario is not valid: {e.one_line()}") from None
    num, whole = "fiu", "iu"
    counts = np.asarray(_require(tree, path, "model/points_per_grain", whole), dtype=np.int64)
    n, w = int(counts.sum()), len(scenario.walls)
    shapes = {
        "model/x": (n, 2), "model/v": (n, 2), "model/F": (n, 3, 3), "reference/initial_positions": (n, 2),
        "reference/mass": (n,), "loop/last_report/wall_forces": (w, 2),
    }  # fmt: skip
    arrays = {}
    for key, shape in shapes.items():
        a = np.asarray(_require(tree, path, key, num), dtype=np.float64)
        if a.shape != shape:
            raise CheckpointError(
                f"checkpoint {path}: malformed: '{key}' has shape {a.shape}, expected {shape} "
                f"({n} points in {len(counts)} grains, {w} walls)"
            )
        arrays[key] = a
    affine = np.asarray(tree.get("model/B", np.zeros((n, 2, 2))))
    if affine.dtype.kind not in num or affine.shape != (n, 2, 2):
        raise CheckpointError(
            f"checkpoint {path}: malformed: 'model/B' has shape {affine.shape} and type {affine.dtype}, "
            f"expected ({n}, 2, 2) float64"
        )
    contacts = np.asarray(_require(tree, path, "model/contacts", num), dtype=np.float64)
    contacts = _contacts_of_version(int(version), contacts)
    if contacts.ndim != 2 or contacts.shape[1] != len(CONTACT_FIELDS):
        raise CheckpointError(
            f"checkpoint {path}: malformed: 'model/contacts' has shape {contacts.shape}, "
            f"expected (M, {len(CONTACT_FIELDS)})"
        )
    step = int(_require(tree, path, "model@step", whole))
    time = float(_require(tree, path, "model@time", num))
    dt = float(_require(tree, path, "model@dt", num))
    if dt != scenario.time.dt:
        raise CheckpointError(
            f"checkpoint {path}: its dt = {dt!r} s differs from its scenario's time.dt = {scenario.time.dt!r} s"
        )
    observers: dict[str, dict] = {}
    for key, value in tree.items():
        if key.startswith("observers/") and "@" in key:
            name, attr = key[len("observers/") :].rsplit("@", 1)
            observers.setdefault(name, {})[attr] = value.item() if isinstance(value, np.generic) else value
    report = {k: int(_require(tree, path, f"loop/last_report@{k}", whole)) for k in KEPT_COUNTS}
    report["wall_forces"] = arrays["loop/last_report/wall_forces"]
    time_step = None
    if any(k.startswith("loop/time_step@") for k in tree):
        kinds = {"largest": num, "smallest": num, "max_cell_fraction": num, "dt": num, "last": num,
                 "streak": whole, "retries": whole, "grow_after": whole}  # fmt: skip
        time_step = {k: np.asarray(_require(tree, path, f"loop/time_step@{k}", v)).item() for k, v in kinds.items()}
        for k in ("stable", "stable_scale"):  # none in checkpoints from before the rotation limit, its scale
            if f"loop/time_step@{k}" in tree:
                time_step[k] = np.asarray(_require(tree, path, f"loop/time_step@{k}", num)).item()
    progress_watch = None
    if any(k.startswith("loop/progress@") for k in tree):
        kinds = {"best": num, "step": whole, "time": num}
        progress_watch = {k: np.asarray(_require(tree, path, f"loop/progress@{k}", v)).item() for k, v in kinds.items()}
    return Checkpoint(
        path=path,
        scenario=scenario,
        scenario_toml=toml,
        softgrain_version=str(writer),
        dt=dt,
        state={
            "time": time, "step": step, "points_per_grain": counts, "x": arrays["model/x"], "v": arrays["model/v"],
            "B": affine.astype(np.float64), "F": arrays["model/F"], "contacts": contacts,
        },  # fmt: skip
        initial_positions=arrays["reference/initial_positions"],
        mass=arrays["reference/mass"],
        last_report=report,
        last_row_step=int(_require(tree, path, "loop@last_row_step", whole)),
        wall_seconds=float(_require(tree, path, "loop@wall_seconds", num)),
        observers=observers,
        time_step=time_step,
        progress_watch=progress_watch,
    )
