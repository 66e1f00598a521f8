"""softgrain.pack: the DEM packer (size law, jamming criterion, separation, output files).

Every test states its reference and its tolerance. The packings are small
(at most 30 grains, about 2 s each) so that the file runs in well under a minute.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import math
import re

import numpy as np
import pytest
from scipy import stats
from scipy.spatial import cKDTree

from softgrain import cli
from softgrain import io as sio
from softgrain import pack as sp
from softgrain.config import load_scenario
from softgrain.errors import OutputError, ScenarioError

D_MIN, D_MAX = 2e-3, 4e-3  # the paper's size range, m


@pytest.fixture(scope="module")
def packing30() -> sp.Packing:
    return sp.pack(30, D_MIN, D_MAX, aspect=1.0, seed=3)


def _no_temp_files(directory) -> bool:
    return [p.name for p in directory.iterdir() if sio.TMP_MARKER in p.name] == []


# --------------------------------------------------------------------------- (1) size law
def test_sampler_matches_the_size_law_ks():
    """Reference: the CDF F(d) = (1/d_min − 1/d)/(1/d_min − 1/d_max) of pdf ∝ d⁻² on [d_min, d_max].
    Tolerance: a one-sample Kolmogorov–Smirnov test on 5000 diameters (seed 2024) must not reject at
    significance 0.01 (p > 0.01); and every diameter lies in [d_min, d_max] exactly."""
    d = sp.sample_diameters(5000, D_MIN, D_MAX, np.random.default_rng(2024))
    assert d.min() >= D_MIN and d.max() <= D_MAX
    result = stats.kstest(d, lambda x: sp.size_cdf(x, D_MIN, D_MAX))
    assert result.pvalue > 0.01, result
    # the same sample is far from the uniform-by-number law it must not be confused with
    assert stats.kstest(d, stats.uniform(D_MIN, D_MAX - D_MIN).cdf).pvalue < 1e-6


def test_equal_area_per_size_class():
    """Reference: pdf ∝ d⁻² means each size class of equal width holds the same total area, π/4 ∫ d² pdf = const.
    5 classes of 0.4 mm on [2, 4] mm, 5000 diameters (seed 7): each class's share of the total area is 1/5.
    Tolerance: 0.03 absolute, about 4 standard deviations (σ ≈ 0.008 for the largest class at n = 5000).
    The number shares follow F instead: the smallest class holds 1/3 of the grains, the largest 1/9 (±0.03)."""
    d = sp.sample_diameters(5000, D_MIN, D_MAX, 7)
    edges = np.linspace(D_MIN, D_MAX, 6)
    area, _ = np.histogram(d, bins=edges, weights=np.pi / 4 * d**2)
    np.testing.assert_allclose(area / area.sum(), 0.2, atol=0.03)
    count, _ = np.histogram(d, bins=edges)
    np.testing.assert_allclose(count / count.sum(), np.diff(sp.size_cdf(edges, D_MIN, D_MAX)), atol=0.03)
    assert count[0] / count.sum() == pytest.approx(1 / 3, abs=0.03)
    assert count[-1] / count.sum() == pytest.approx(1 / 9, abs=0.03)


def test_sampler_is_reproducible():
    """Reference: numpy's default_rng stream. Tolerance: bit-identical for the same seed; different otherwise."""
    a = sp.sample_diameters(100, D_MIN, D_MAX, 5)
    assert np.array_equal(a, sp.sample_diameters(100, D_MIN, D_MAX, np.random.default_rng(5)))
    assert not np.array_equal(a, sp.sample_diameters(100, D_MIN, D_MAX, 6))


# --------------------------------------------------------------------------- (2) reproducibility
def test_same_seed_same_bytes_different_seed_different(tmp_path, packing30):
    """Reference: the packing of the fixture (30 grains, seed 3). Tolerance: a second run with the same seed
    writes byte-identical CSV and JSON files; seed 4 writes a different CSV."""
    sp.write_packing(packing30, tmp_path / "a.csv")
    sp.write_packing(sp.pack(30, D_MIN, D_MAX, aspect=1.0, seed=3), tmp_path / "b.csv")
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    meta_a, meta_b = (json.loads((tmp_path / f"{s}.json").read_text()) for s in "ab")
    assert meta_a.pop("csv") == "a.csv" and meta_b.pop("csv") == "b.csv"
    assert meta_a == meta_b
    sp.write_packing(sp.pack(30, D_MIN, D_MAX, aspect=1.0, seed=4), tmp_path / "c.csv")
    assert (tmp_path / "a.csv").read_bytes() != (tmp_path / "c.csv").read_bytes()


# --------------------------------------------------------------------------- (3) jamming and separation
def test_packing_is_jammed_by_its_own_criterion(packing30):
    """Reference: the jamming criterion of softgrain.pack (JAMMING_CRITERION), re-evaluated independently with
    overlap_energy. Tolerances: the jammed state has E/N > JAMMING_ENERGY (and equals the reported value to
    1e-9 relative); the unjammed state it was compressed from has E/N <= JAMMING_ENERGY, at
    phi_J (1 − PHI_RTOL) <= phi_u < phi_J; the jammed state is a minimum: |dE/dx|_inf · d_mean <= 1e-10, i.e.
    forces balanced to 1e-5 of a typical contact force (relative overlap ~ 1e-5)."""
    p = packing30
    e, g = sp.overlap_energy(p.centers, p.jammed_diameters, p.width, p.height)
    assert e / p.n > sp.JAMMING_ENERGY
    assert e / p.n == pytest.approx(p.energy_per_grain_jammed, rel=1e-9)
    assert np.max(np.abs(g)) * np.mean(p.jammed_diameters) <= 1e-10
    e_u, _ = sp.overlap_energy(p.unjammed_centers, p.jammed_diameters, p.unjammed_width, p.unjammed_height)
    assert e_u / p.n <= sp.JAMMING_ENERGY
    assert p.phi_jammed * (1 - sp.PHI_RTOL) <= p.phi_unjammed < p.phi_jammed
    area = np.pi / 4 * np.sum(p.jammed_diameters**2)
    assert area / (p.width * p.height) == pytest.approx(p.phi_jammed, rel=1e-12)
    assert area / (p.unjammed_width * p.unjammed_height) == pytest.approx(p.phi_unjammed, rel=1e-12)
    assert p.unjammed_width / p.unjammed_height == pytest.approx(p.aspect, rel=1e-12)


def test_jammed_packing_is_isostatic(packing30):
    """Reference: Maxwell counting for frictionless disks between fixed walls: a jammed network under
    compression needs N_c >= 2 N' + 1 contacts (N' non-rattlers; 2 N' degrees of freedom plus one state of
    self-stress), and just above jamming (phi − phi_J <= 1e-4) it is nearly isostatic (O'Hern et al. 2003:
    Z − Z_iso ∝ (phi − phi_J)^(1/2)). Tolerance: 1 <= N_c − 2 N' <= 3."""
    p = packing30
    excess = p.contacts_grain_grain + p.contacts_grain_wall - 2 * (p.n - p.rattlers)
    assert 1 <= excess <= 3, excess
    assert p.mean_contact_number == pytest.approx(2 * p.contacts_grain_grain / p.n, rel=1e-15)
    assert 0 < p.mean_contact_number <= p.mean_contact_number_without_rattlers < 4


def test_jammed_packing_fraction_is_physical(packing30):
    """Reference: random close packing of polydisperse frictionless disks, phi_J ≈ 0.84 with periodic
    boundaries (O'Hern et al. 2003: 0.842 bidisperse); flat walls lower it, the layer next to a wall being
    looser, by about 0.5/sqrt(N) (measured here: 0.81–0.82 at N = 300, 0.745–0.78 for N = 30 over seeds 0–5),
    and the 0.80–0.87 of large periodic packings does not apply to 30 grains in a box. A crystal would be
    near 0.9069, a loose or half-minimised state well below 0.7. Tolerance: 0.70 <= phi_J <= 0.84."""
    assert 0.70 <= packing30.phi_jammed <= 0.84


def test_separated_packing_has_no_overlap(packing30):
    """Reference: the shrink rule of the module docstring, recomputed here from the jammed state.
    Tolerances: shrink_factor equals (1 − SEPARATION_MARGIN)(1 − largest relative overlap) to 1e-15; after
    shrinking no pair overlaps (cKDTree) and no disk crosses a wall, each with a relative clearance of at
    least SEPARATION_MARGIN/2; centres inside [0, width] × [0, height]; phi = phi_J · f² to 1e-12."""
    p = packing30
    x, d0, d = p.centers, p.jammed_diameters, p.diameters
    assert np.all((x >= 0) & (x <= [p.width, p.height]))
    pairs = cKDTree(x).query_pairs(d0.max(), output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    dist = np.hypot(*(x[i] - x[j]).T)
    wall_gap = np.concatenate([x[:, 0], p.width - x[:, 0], x[:, 1], p.height - x[:, 1]])
    radius = np.tile(d0 / 2, 4)
    largest = max(np.max(1 - dist / ((d0[i] + d0[j]) / 2)), np.max(1 - wall_gap / radius))
    assert largest > 0  # the jammed state does overlap
    assert p.max_overlap == pytest.approx(largest, rel=1e-12)
    assert 0 < p.mean_overlap <= p.max_overlap < 1e-3
    assert p.shrink_factor == pytest.approx((1 - sp.SEPARATION_MARGIN) * (1 - largest), rel=1e-15)
    np.testing.assert_array_equal(d, d0 * p.shrink_factor)
    clearance_pairs = dist / ((d[i] + d[j]) / 2) - 1
    clearance_walls = wall_gap / np.tile(d / 2, 4) - 1
    assert clearance_pairs.min() >= sp.SEPARATION_MARGIN / 2
    assert clearance_walls.min() >= sp.SEPARATION_MARGIN / 2
    assert p.phi == pytest.approx(p.phi_jammed * p.shrink_factor**2, rel=1e-12)
    assert np.pi / 4 * np.sum(d**2) / (p.width * p.height) == pytest.approx(p.phi, rel=1e-12)


def test_single_disk_jams_when_it_touches_the_walls():
    """Reference: one disk of diameter d jams when the box closes on it: a square box of side d gives
    phi_J = pi/4; a box of aspect 4 jams when its height reaches d: phi_J = pi/16 (below the start 0.5, so
    this exercises the expansion branch). Tolerance: phi_J within [1, 1 + 2 PHI_RTOL] of the exact value."""
    square = sp.pack(1, D_MIN, D_MAX, aspect=1.0, seed=0)
    assert 1.0 <= square.phi_jammed / (math.pi / 4) <= 1 + 2 * sp.PHI_RTOL
    flat = sp.pack(1, D_MIN, D_MAX, aspect=4.0, seed=0)
    assert 1.0 <= flat.phi_jammed / (math.pi / 16) <= 1 + 2 * sp.PHI_RTOL
    assert flat.height == pytest.approx(flat.jammed_diameters[0], rel=2 * sp.PHI_RTOL)


def test_csv_is_a_valid_packing_file(tmp_path, packing30):
    """Reference: the scenario loader (softgrain.config), which rejects overlapping grains and grains that
    cross a wall (touching tolerance 1e-12). Tolerance: the written CSV loads as a [packing] file between the
    four box walls without a problem, and its x, y, diameter read back bit-identical to the Packing."""
    csv_path, _ = sp.write_packing(packing30, tmp_path / "packing.csv")
    with open(csv_path, newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["x", "y", "diameter"]
    values = np.array([[float(v) for v in row] for row in rows[1:]])
    np.testing.assert_array_equal(values[:, :2], packing30.centers)
    np.testing.assert_array_equal(values[:, 2], packing30.diameters)
    w, h = packing30.width, packing30.height
    scenario = load_scenario({
        "time": {"dt": 1e-7, "end": 1e-6},
        "discretisation": {"cell_size": 5e-4},
        "material": [{"name": "rubber", "model": "neo_hookean", "lambda": 100e6, "mu": 1.5e6, "density": 990}],
        "packing": {"file": str(csv_path), "material": "rubber"},
        "wall": [
            {"name": "bottom", "point": [0.0, 0.0], "normal": [0, 1]},
            {"name": "top", "point": [0.0, h], "normal": [0, -1]},
            {"name": "left", "point": [0.0, 0.0], "normal": [1, 0]},
            {"name": "right", "point": [w, 0.0], "normal": [-1, 0]},
        ],
    })  # fmt: skip
    assert len(scenario.grains) == packing30.n


# --------------------------------------------------------------------------- (4) invalid parameters
GOOD = {"grains": 10, "d_min": D_MIN, "d_max": D_MAX, "aspect": 1.0, "seed": 0}
BAD = [
    ("grains", 0), ("grains", -3), ("grains", 2.5), ("grains", True), ("grains", "10"),
    ("grains", sp.MAX_GRAINS + 1),
    ("d_min", 0.0), ("d_min", -1e-3), ("d_min", float("nan")), ("d_min", float("inf")), ("d_min", "2e-3"),
    ("d_max", D_MIN), ("d_max", 1e-3), ("d_max", float("inf")), ("d_max", None),
    ("d_min", 1e-200), ("d_max", 1e9), ("d_max", 101 * D_MIN),  # issue 14: 1e-200 was a ZeroDivisionError
    ("aspect", 0.0), ("aspect", -1.0), ("aspect", float("nan")), ("aspect", float("inf")),
    ("aspect", 1e-300), ("aspect", 1e300),  # issue 14: both were a ValueError traceback from the cell list
    ("seed", -1), ("seed", 1.5), ("seed", False),
]  # fmt: skip


@pytest.mark.parametrize(("key", "value"), BAD)
def test_invalid_parameter_names_the_option(key, value, monkeypatch):
    """Reference: the allowed ranges of validate_parameters (integer grains in [1, MAX_GRAINS],
    diameters in DIAMETER_RANGE with d_min < d_max <= MAX_SIZE_RATIO d_min, aspect in ASPECT_RANGE, integer
    seed >= 0). Tolerance: exact — a ScenarioError with
    one problem whose key is the parameter and whose value is the one given, raised before any sampling."""

    def no_work(*args, **kwargs):
        raise AssertionError("work started before validation")

    monkeypatch.setattr(sp.protocol, "sample_diameters", no_work)  # where pack() looks it up
    with pytest.raises(ScenarioError) as info:
        sp.pack(**{**GOOD, key: value})
    assert [p[0] for p in info.value.problems] == [key]
    problem = info.value.problems[0]
    assert problem[1] is value or problem[1] == value
    assert problem[2]  # says what is allowed


def test_every_problem_is_listed_at_once():
    """Reference: ScenarioError's contract (every problem found, at once). Tolerance: exact keys."""
    with pytest.raises(ScenarioError) as info:
        sp.validate_parameters(0, -1.0, -2.0, 0.0, -1)
    assert [p[0] for p in info.value.problems] == ["grains", "d_min", "d_max", "aspect", "seed"]


@pytest.mark.parametrize(
    ("option", "value"),
    [("--grains", "0"), ("--grains", "3.5"), ("--grains", "many"), ("--d-min", "-1"), ("--d-min", "abc"),
     ("--d-max", "1e-3"), ("--d-min", "1e-200"), ("--aspect", "0"), ("--aspect", "nan"), ("--aspect", "1e300"),
     ("--seed", "-2")],
)  # fmt: skip
def test_command_line_problem_names_the_option(option, value, tmp_path):
    """Reference: the options of cli.add_pack_arguments. Tolerance: exact — a ScenarioError whose problem key is the
    option as typed (``--d-min``) and whose message shows the value; nothing is written."""
    parser = argparse.ArgumentParser()
    cli.add_pack_arguments(parser)
    args = parser.parse_args([option, value, "-o", str(tmp_path / "p.csv")])
    with pytest.raises(ScenarioError) as info:
        cli.run_pack(args)
    assert [p[0] for p in info.value.problems] == [option]
    assert option in str(info.value) and value in str(info.value)
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- (5) output files
def test_output_files_and_sidecar(tmp_path, packing30):
    """Reference: the sidecar contract of write_packing. Tolerance: exact — both files exist, no temporary file
    is left, the JSON holds the box, the parameters, phi_J, phi, Z, the overlaps, the shrink factor, the
    criterion and the CSV's SHA-256, and its floats are the Packing's bit for bit."""
    csv_path, json_path = sp.write_packing(packing30, tmp_path / "pack.csv")
    assert json_path == tmp_path / "pack.json" == sp.sidecar_path(csv_path)
    assert _no_temp_files(tmp_path)
    meta = json.loads(json_path.read_text())
    p = packing30
    expected = {
        "width": p.width, "height": p.height, "n": 30, "d_min": D_MIN, "d_max": D_MAX, "aspect": 1.0, "seed": 3,
        "phi_jammed": p.phi_jammed, "phi": p.phi, "mean_contact_number": p.mean_contact_number,
        "max_relative_overlap": p.max_overlap, "shrink_factor": p.shrink_factor,
        "jamming_criterion": sp.JAMMING_CRITERION, "csv": "pack.csv",
        "csv_sha256": hashlib.sha256(csv_path.read_bytes()).hexdigest(),
    }  # fmt: skip
    assert {k: meta[k] for k in expected} == expected
    assert "softgrain_version" in meta
    assert len(meta["history"]) == len(p.history)


def test_existing_output_is_not_overwritten(tmp_path, packing30):
    """Reference: OutputError for an existing output unless overwrite=True. Tolerance: exact bytes — refused
    writes leave both files as they were; overwrite=True replaces them."""
    (tmp_path / "p.csv").write_text("old csv")
    with pytest.raises(OutputError, match="already exists"):
        sp.write_packing(packing30, tmp_path / "p.csv")
    assert (tmp_path / "p.csv").read_text() == "old csv" and not (tmp_path / "p.json").exists()
    (tmp_path / "q.json").write_text("old json")  # the sidecar alone also blocks
    with pytest.raises(OutputError, match="q.json"):
        sp.write_packing(packing30, tmp_path / "q.csv")
    assert (tmp_path / "q.json").read_text() == "old json" and not (tmp_path / "q.csv").exists()
    sp.write_packing(packing30, tmp_path / "p.csv", overwrite=True)
    assert (tmp_path / "p.csv").read_text() == packing30.csv_text()


def test_failed_write_keeps_old_files_and_leaves_no_temp(tmp_path, packing30, monkeypatch):
    """Reference: softgrain.io's atomic writes (temporary file + os.replace). Tolerance: exact — when the move
    onto the target fails, an OutputError is raised, the old CSV and JSON are untouched and no temporary
    file remains."""
    (tmp_path / "p.csv").write_text("old csv")
    (tmp_path / "p.json").write_text("old json")

    def boom(src, dst):
        raise OSError("disk on fire")

    monkeypatch.setattr(sio.os, "replace", boom)
    with pytest.raises(OutputError, match="disk on fire"):
        sp.write_packing(packing30, tmp_path / "p.csv", overwrite=True)
    assert (tmp_path / "p.csv").read_text() == "old csv"
    assert (tmp_path / "p.json").read_text() == "old json"
    assert _no_temp_files(tmp_path)


@pytest.mark.parametrize("name", ["p.json", "missing/p.csv", "adir"])
def test_bad_output_path_is_refused(tmp_path, packing30, name):
    """Reference: check_output. Tolerance: exact — a .json path (its own sidecar), a missing directory and an
    existing directory give an OutputError."""
    (tmp_path / "adir").mkdir()
    with pytest.raises(OutputError):
        sp.write_packing(packing30, tmp_path / name, overwrite=True)


def test_command_line_checks_the_output_before_packing(tmp_path, monkeypatch):
    """Reference: cli.run_pack validates before any work. Tolerance: exact — an existing output without
    --overwrite gives an OutputError and the packer is never called."""
    (tmp_path / "p.csv").write_text("old")
    monkeypatch.setattr(sp, "pack", lambda **kw: pytest.fail("packed before checking the output"))
    parser = argparse.ArgumentParser()
    cli.add_pack_arguments(parser)
    with pytest.raises(OutputError, match="--overwrite"):
        cli.run_pack(parser.parse_args(["-o", str(tmp_path / "p.csv")]))
    assert (tmp_path / "p.csv").read_text() == "old"


def test_command_line_end_to_end(tmp_path, capsys):
    """Reference: the options -n/--grains, --d-min, --d-max, --aspect, --seed, -o/--output, --overwrite.
    Tolerance: exact — exit status 0, both files written, the JSON records the options, a summary on stderr;
    a second run needs --overwrite and then writes the same bytes."""
    parser = argparse.ArgumentParser()
    cli.add_pack_arguments(parser)
    argv = ["-n", "8", "--d-min", "1e-3", "--d-max", "3e-3", "--aspect", "2", "--seed", "11", "-o", str(tmp_path / "p.csv")]
    assert cli.run_pack(parser.parse_args(argv)) == 0
    meta = json.loads((tmp_path / "p.json").read_text())
    assert (meta["n"], meta["d_min"], meta["d_max"], meta["aspect"], meta["seed"]) == (8, 1e-3, 3e-3, 2.0, 11)
    assert meta["width"] / meta["height"] == pytest.approx(2.0, rel=1e-12)
    assert "phi_J" in capsys.readouterr().err
    first = (tmp_path / "p.csv").read_bytes()
    with pytest.raises(OutputError):
        cli.run_pack(parser.parse_args(argv))
    assert cli.run_pack(parser.parse_args([*argv, "--overwrite"])) == 0
    assert (tmp_path / "p.csv").read_bytes() == first


def test_cli_pack_takes_the_design_form_and_loads_as_a_packing(tmp_path):
    """`softgrain pack --n N --d D_MIN D_MAX -o FILE` (DESIGN.md §3) writes a packing that a
    scenario's [packing] reads, with a clear exit status 2 for a bad option."""
    from softgrain.cli import main
    from softgrain.config import load_scenario

    out = tmp_path / "p.csv"
    assert main(["pack", "--n", "8", "--d", "2e-3", "3e-3", "--seed", "4", "-o", str(out)]) == 0
    box = json.loads(out.with_suffix(".json").read_text())
    scenario = load_scenario({
        "time": {"dt": 1e-6, "end": 1e-5}, "discretisation": {"cell_size": 4e-4},
        "material": [{"name": "m", "model": "neo_hookean", "lambda": 3e6, "mu": 1.5e6, "density": 990}],
        "packing": {"file": str(out), "material": "m"},
        "wall": [{"name": "bottom", "point": [0, 0], "normal": [0, 1]},
                 {"name": "top", "point": [0, box["height"]], "normal": [0, -1]}],
    })  # fmt: skip
    assert len(scenario.grains) == 8
    assert main(["pack", "--n", "8", "--d", "3e-3", "2e-3", "-o", str(tmp_path / "q.csv")]) == 2


# --------------------------------------------------------------------------- progress
def test_progress_follows_every_relaxation_and_the_bracket_of_phi_j(packing30):
    """Issue 14: `softgrain pack -n 1000000` printed nothing for minutes. `pack` now reports at every
    FIRE iteration. Reference: the packing's own history (phi, E/N, iterations) of the same seed:
    one report per iteration of each relaxation, at its phi; once phi_J is bracketed, the bracket
    lies between the history's unjammed and jammed states and narrows, and the bisections said to
    be left never exceed what the bracket needs."""
    seen = []
    packing = sp.pack(30, D_MIN, D_MAX, aspect=1.0, seed=3, progress=seen.append)
    assert packing.history == packing30.history  # reporting changes nothing
    per_relaxation = [[p for p in seen if p.relaxations == k] for k in range(len(packing.history))]
    for reports, (phi, _, iterations) in zip(per_relaxation, packing.history):
        assert [p.iteration for p in reports] == list(range(iterations + 1))
        assert all(p.phi == phi for p in reports)
    bracketed = [r[0] for r in per_relaxation if r[0].jammed is not None]
    assert bracketed, "the bracket of phi_J never closed"
    widths = [p.jammed - p.unjammed for p in bracketed]
    assert all(b <= a for a, b in zip(widths, widths[1:]))
    for p in bracketed:
        assert p.unjammed < p.jammed and 2.0 ** (p.relaxations_left() - 1) * sp.PHI_RTOL * p.jammed >= p.jammed - p.unjammed
    assert bracketed[-1].jammed == pytest.approx(packing.phi_jammed, rel=sp.PHI_RTOL)


def test_pack_prints_progress_lines(tmp_path, monkeypatch, capsys):
    """The command line prints those reports (every PACK_PROGRESS_SECONDS, here at every iteration)."""
    monkeypatch.setattr(cli, "PACK_PROGRESS_SECONDS", 0.0)
    args = argparse.Namespace(grains="30", d_min="2e-3", d_max="4e-3", d=None, aspect="1", seed="3", dimension="2",
                              output=str(tmp_path / "p.csv"), overwrite=False)  # fmt: skip
    assert cli.run_pack(args) == 0
    lines = capsys.readouterr().err.splitlines()
    first = r"pack: relaxation 1 at phi = 0\.500000, FIRE iteration 0, E/N = \d\.\d\de-\d\d; phi_J not bracketed yet"
    assert re.fullmatch(first, lines[0]), lines[0]
    assert any("phi_J in (" in line and "relaxations left, ETA" in line for line in lines)
    assert lines[-2].startswith("packed 30 grains")
