"""softgrain.pack in 3D (``dimension=3``, issue 15): frictionless rigid spheres jammed in a box.

Every test states its reference and its tolerance. The 2D packer's own tests are in
test_pack.py; its outputs are the committed examples/compaction/packing_*.csv, which
tests/regression check. The jammed packing here has 200 spheres (about 7 s); the others are
of at most 30 spheres (under a second each).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import integrate, stats
from scipy.spatial import cKDTree

from softgrain import cli
from softgrain import pack as sp
from softgrain.config import load_scenario
from softgrain.config.packing import PACKING_3D
from softgrain.errors import ScenarioError

D_MIN, D_MAX = 2e-3, 4e-3  # the paper's size range, m
EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "compaction"


@pytest.fixture(scope="module")
def spheres200() -> sp.Packing:
    return sp.pack(200, D_MIN, D_MAX, aspect=1.0, seed=0, dimension=3)


@pytest.fixture(scope="module")
def spheres30() -> sp.Packing:
    return sp.pack(30, D_MIN, D_MAX, aspect=1.0, seed=3, dimension=3)


# --------------------------------------------------------------------------- (1) the size law in 3D
def test_the_cdf_is_the_analytic_one():
    """Reference: F(d) = ∫_{d_min}^d s⁻³ ds / ∫_{d_min}^{d_max} s⁻³ ds, by scipy's adaptive quadrature
    (independent of the closed form in size_cdf). Tolerance: 1e-12 absolute (quad's error estimate is
    below 1e-14 here), at 9 points inside and at both ends; 0 below d_min and 1 above d_max exactly.
    In 2D the same quadrature of s⁻² gives size_cdf's 2D law."""
    for dimension in (2, 3):
        total = integrate.quad(lambda s: s**-dimension, D_MIN, D_MAX)[0]
        for d in np.linspace(D_MIN, D_MAX, 11):
            expected = integrate.quad(lambda s: s**-dimension, D_MIN, d)[0] / total
            assert sp.size_cdf(d, D_MIN, D_MAX, dimension) == pytest.approx(expected, abs=1e-12)
        assert sp.size_cdf([1e-3, 5e-3], D_MIN, D_MAX, dimension).tolist() == [0.0, 1.0]


def test_sampler_matches_the_3d_size_law_ks():
    """Reference: size_cdf in 3D (checked above against the quadrature). Tolerance: a one-sample
    Kolmogorov–Smirnov test on 5000 diameters (seed 2024) must not reject at significance 0.01; the
    same sample must be rejected (p < 1e-6) by the 2D law d⁻², which is what a 3D packer drawing
    the 2D way would give; every diameter lies in [d_min, d_max]."""
    d = sp.sample_diameters(5000, D_MIN, D_MAX, np.random.default_rng(2024), dimension=3)
    assert d.min() >= D_MIN and d.max() <= D_MAX
    assert stats.kstest(d, lambda x: sp.size_cdf(x, D_MIN, D_MAX, 3)).pvalue > 0.01
    assert stats.kstest(d, lambda x: sp.size_cdf(x, D_MIN, D_MAX, 2)).pvalue < 1e-6


def test_equal_volume_per_size_class():
    """Reference: pdf ∝ d⁻³ means each size class of equal width holds the same total volume,
    π/6 ∫ d³ pdf = const: 5 classes of 0.4 mm on [2, 4] mm hold 1/5 each. 20 000 diameters (seed 7).
    Tolerance: 0.02 absolute. By the delta method the share of class k has the standard deviation
    sqrt(Var(v (1_k − 1/5)) / n) / E[v] (v the volume of a grain): 0.0024 for the smallest class to
    0.0043 for the largest at n = 20 000 (quadrature of the pdf), so 0.02 is 4.7 σ or more. The area
    shares, which the 2D law makes equal, are not: the smallest class holds 0.257 of the area
    (∫_2^2.4 d² d⁻³ / ∫_2^4 d² d⁻³ = ln 1.2 / ln 2), the largest 0.161."""
    d = sp.sample_diameters(20_000, D_MIN, D_MAX, 7, dimension=3)
    edges = np.linspace(D_MIN, D_MAX, 6)
    volume, _ = np.histogram(d, bins=edges, weights=np.pi / 6 * d**3)
    np.testing.assert_allclose(volume / volume.sum(), 0.2, atol=0.02)
    area, _ = np.histogram(d, bins=edges, weights=d**2)
    assert area[0] / area.sum() == pytest.approx(math.log(1.2) / math.log(2), abs=0.02)
    assert area[-1] / area.sum() == pytest.approx(math.log(4 / 3.6) / math.log(2), abs=0.02)


def test_the_2d_draw_is_unchanged():
    """Reference: the 2D inverse CDF d = 1 / (1/d_min − u (1/d_min − 1/d_max)) on the uniforms of
    numpy.random.default_rng(seed), written out here. Tolerance: bit for bit, with dimension=2 and
    with the default; and the 3D draw consumes the same uniforms: d = (1/d_min² − u (1/d_min² −
    1/d_max²))^(−1/2), to 1 ulp (4 relative units of 1e-16)."""
    u = np.random.default_rng(5).random(1000)
    expected = np.clip(1.0 / (1.0 / D_MIN - u * (1.0 / D_MIN - 1.0 / D_MAX)), D_MIN, D_MAX)
    assert np.array_equal(sp.sample_diameters(1000, D_MIN, D_MAX, 5), expected)
    assert np.array_equal(sp.sample_diameters(1000, D_MIN, D_MAX, 5, dimension=2), expected)
    d3 = 1.0 / np.sqrt(D_MIN**-2 - u * (D_MIN**-2 - D_MAX**-2))
    np.testing.assert_allclose(sp.sample_diameters(1000, D_MIN, D_MAX, 5, dimension=3), d3, rtol=4e-16, atol=0)


# --------------------------------------------------------------------------- (2) jamming of spheres
def _non_rattler_contacts(p: sp.Packing):
    """The contacts of the jammed state, recounted from its centres and sampled diameters
    (find_contacts, independent of the Packing's own counts): grain–grain and grain–wall contacts
    among non-rattlers, and the number of non-rattlers."""
    c = sp.dem.find_contacts(p.centers, 0.5 * p.jammed_diameters, (p.width, p.height, p.depth))
    alive = ~c.rattler
    pairs = c.pairs[alive[c.pairs[:, 0]] & alive[c.pairs[:, 1]]]
    walls = c.wall_grains[alive[c.wall_grains]]
    return len(pairs), len(walls), int(alive.sum()), c


def test_spheres_jam_isostatically(spheres200):
    """Reference: Maxwell counting for frictionless spheres between fixed walls (O'Hern, Silbert, Liu
    & Nagel, PRE 68, 011306, 2003): N' non-rattlers have d N' = 3 N' degrees of freedom (no rotation
    is constrained without friction), and a network jammed under compression needs one contact more
    than that, N_c ≥ 3 N' + 1, grain–grain and grain–wall contacts counted; just above jamming
    (phi − phi_J ≤ 1e-4 phi_J) it is isostatic up to a few contacts. Tolerance: 1 ≤ N_c − 3 N' ≤ 3,
    i.e. 2 N_c / N' ∈ [6 + 2/N', 6 + 6/N']: "Z = 2d = 6" with the walls' constraints counted.
    The grain–grain Z without rattlers is then 6 − 2 (N_w' − (N_c − 3 N'))/N' with N_w' the wall
    contacts: far below 6 in a box a few diameters wide, where nearly one grain in two touches a
    wall, so it is the count with walls that is asserted; the Packing's Z without rattlers must be
    the recount's 2 N_gg' / N'. Every non-rattler has ≥ d + 1 = 4 contacts (the 3D rule)."""
    p = spheres200
    n_gg, n_gw, n_alive, c = _non_rattler_contacts(p)
    excess = n_gg + n_gw - 3 * n_alive
    assert 1 <= excess <= 3, (excess, n_gg, n_gw, n_alive)
    assert p.rattlers == p.n - n_alive
    assert p.mean_contact_number_without_rattlers == pytest.approx(2 * n_gg / n_alive, rel=1e-15)
    assert p.mean_contact_number == pytest.approx(2 * p.contacts_grain_grain / p.n, rel=1e-15)
    count = np.bincount(c.pairs.ravel(), minlength=p.n) + np.bincount(c.wall_grains, minlength=p.n)
    assert count[~c.rattler].min() >= 4
    alive = ~c.rattler  # a rattler had < 4 contacts with the grains left when it was removed, so with these
    held = np.bincount(c.pairs[alive[c.pairs[:, 0]]][:, 1], minlength=p.n) + np.bincount(
        c.pairs[alive[c.pairs[:, 1]]][:, 0], minlength=p.n) + np.bincount(c.wall_grains, minlength=p.n)
    assert held[c.rattler].max(initial=0) < 4
    assert 0 < p.mean_contact_number <= p.mean_contact_number_without_rattlers < 6


def test_jammed_state_is_a_force_balanced_minimum(spheres200):
    """Reference: the jamming criterion (JAMMING_CRITERION), re-evaluated with overlap_energy in 3D.
    Tolerances: E/N > JAMMING_ENERGY and equal to the reported value to 1e-9 relative; |dE/dx|_inf ·
    d_mean ≤ 1e-10 (forces balanced to 1e-5 of a typical contact force); the unjammed state it came
    from has E/N ≤ JAMMING_ENERGY at phi_J (1 − PHI_RTOL) ≤ phi_u < phi_J; phi_J is the sphere volume
    over the box volume to 1e-12, the box has aspect 1 and depth = width."""
    p = spheres200
    assert p.dimension == 3 and p.centers.shape == (200, 3)
    e, g = sp.overlap_energy(p.centers, p.jammed_diameters, p.width, p.height, p.depth)
    assert e / p.n > sp.JAMMING_ENERGY
    assert e / p.n == pytest.approx(p.energy_per_grain_jammed, rel=1e-9)
    assert np.max(np.abs(g)) * np.mean(p.jammed_diameters) <= 1e-10
    e_u, _ = sp.overlap_energy(p.unjammed_centers, p.jammed_diameters, p.unjammed_width, p.unjammed_height,
                               p.unjammed_depth)  # fmt: skip
    assert e_u / p.n <= sp.JAMMING_ENERGY
    assert p.phi_jammed * (1 - sp.PHI_RTOL) <= p.phi_unjammed < p.phi_jammed
    volume = np.pi / 6 * np.sum(p.jammed_diameters**3)
    assert volume / (p.width * p.height * p.depth) == pytest.approx(p.phi_jammed, rel=1e-12)
    assert p.width == p.depth and p.width / p.height == pytest.approx(1.0, rel=1e-15)


def _interior_fraction(p: sp.Packing, margin: float, k: int = 40) -> float:
    """The volume fraction of the box's interior, farther than ``margin`` from every wall: the share
    of a k³ grid of points there that lie inside a sphere (its 16 nearest centres searched)."""
    axes = [np.linspace(margin, side - margin, k) for side in (p.width, p.height, p.depth)]
    points = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    dist, idx = cKDTree(p.centers).query(points, k=16)
    return float(np.mean(np.any(dist < 0.5 * p.diameters[idx], axis=1)))


def test_jammed_packing_fraction_is_that_of_random_close_packing_less_the_walls(spheres200):
    """Reference: random close packing of frictionless spheres, phi_J ≈ 0.64 for monodisperse
    spheres with periodic boundaries (O'Hern et al. 2003); the size ratio 2 of d⁻³ (a size spread
    of about 19 %) raises it by about 0.01 (smaller grains fill the gaps of larger ones).
    Tolerances: (a) away from the walls — farther than d_max from each — the volume fraction lies in
    [0.58, 0.68]: 0.64 ± 0.04, the window (about 3 mean diameters wide, some 25 grain volumes) seeing
    a few % of fluctuation and the remains of the walls' layering (0.61–0.63 over seeds 0–2);
    (b) the box as a whole is looser: a wall cannot be tiled by spheres, so the layer within a
    radius of it is less dense than the bulk; with at most that whole layer empty,
    phi_in (1 − d_mean/L)³ ≤ phi_J < phi_in (L the side)."""
    p = spheres200
    inside = _interior_fraction(p, D_MAX)
    assert 0.58 <= inside <= 0.68, inside
    side = p.width
    assert inside * (1 - np.mean(p.jammed_diameters) / side) ** 3 <= p.phi_jammed < inside, (p.phi_jammed, inside)


def test_one_sphere_jams_when_the_cube_closes_on_it():
    """Reference: one sphere of diameter d in a cube jams when the side reaches d: phi_J = pi/6; in a
    box of aspect 2 (w = l = 2h) when the height reaches d: phi_J = (pi/6)/4 (below the start 0.5, so
    this exercises the expansion branch). Tolerance: phi_J within [1, 1 + 2 PHI_RTOL] of the exact
    value, the bisection's precision."""
    cube = sp.pack(1, D_MIN, D_MAX, aspect=1.0, seed=0, dimension=3)
    assert 1.0 <= cube.phi_jammed / (math.pi / 6) <= 1 + 2 * sp.PHI_RTOL
    flat = sp.pack(1, D_MIN, D_MAX, aspect=2.0, seed=0, dimension=3)
    assert 1.0 <= flat.phi_jammed / (math.pi / 24) <= 1 + 2 * sp.PHI_RTOL
    assert flat.height == pytest.approx(flat.jammed_diameters[0], rel=2 * sp.PHI_RTOL)
    assert flat.depth == flat.width


def test_separation_leaves_every_sphere_clear(spheres30):
    """Reference: the separation step of softgrain.pack (every diameter times shrink_factor, centres and
    box kept). Tolerance: after it, every pair and wall clearance is at least SEPARATION_MARGIN/2 of its
    touching distance, and phi = phi_J · shrink_factor³ to 1e-12."""
    p = spheres30
    x, d = p.centers, p.diameters
    i, j = np.triu_indices(p.n, 1)
    dist = np.linalg.norm(x[i] - x[j], axis=1)
    assert (dist / ((d[i] + d[j]) / 2) - 1).min() >= sp.SEPARATION_MARGIN / 2
    box = np.array([p.width, p.height, p.depth])
    gaps = np.concatenate([x, box - x], axis=1)
    assert (gaps / (d[:, None] / 2) - 1).min() >= sp.SEPARATION_MARGIN / 2
    assert p.phi == pytest.approx(p.phi_jammed * p.shrink_factor**3, rel=1e-12)


# --------------------------------------------------------------------------- (3) files and reproducibility
def test_same_seed_same_bytes_different_seed_different(tmp_path, spheres30):
    """Reference: the packing of the fixture (30 spheres, seed 3). Tolerance: a second run with the same
    seed writes byte-identical CSV and JSON; seed 4 writes a different CSV."""
    sp.write_packing(spheres30, tmp_path / "a.csv")
    sp.write_packing(sp.pack(30, D_MIN, D_MAX, aspect=1.0, seed=3, dimension=3), tmp_path / "b.csv")
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    meta_a, meta_b = (json.loads((tmp_path / f"{s}.json").read_text()) for s in "ab")
    assert meta_a.pop("csv") == "a.csv" and meta_b.pop("csv") == "b.csv"
    assert meta_a == meta_b
    sp.write_packing(sp.pack(30, D_MIN, D_MAX, aspect=1.0, seed=4, dimension=3), tmp_path / "c.csv")
    assert (tmp_path / "a.csv").read_bytes() != (tmp_path / "c.csv").read_bytes()


def test_the_csv_has_a_z_column_and_the_sidecar_the_three_sides(tmp_path, spheres30):
    """Reference: the file contract of softgrain.pack (x, y, z, diameter; the JSON records the dimension
    and the box's three sides). Tolerance: exact — the values read back bit-identical to the Packing,
    and the JSON's sides, dimension, size law and rattler rule (>= 4 contacts) are the 3D ones."""
    csv_path, json_path = sp.write_packing(spheres30, tmp_path / "p.csv")
    lines = csv_path.read_text().splitlines()
    assert lines[0] == "x,y,z,diameter"
    values = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    np.testing.assert_array_equal(values[:, :3], spheres30.centers)
    np.testing.assert_array_equal(values[:, 3], spheres30.diameters)
    meta = json.loads(json_path.read_text())
    p = spheres30
    assert (meta["dimension"], meta["width"], meta["height"], meta["depth"]) == (3, p.width, p.height, p.depth)
    assert meta["size_law"].startswith("pdf(d) ~ d^-3") and "volume per size class" in meta["size_law"]
    assert ">= 4 contacts" in meta["contact_number_definition"]
    assert "six sides" in meta["units"]


def test_a_2d_sidecar_has_no_dimension_key(tmp_path):
    """Reference: the 2D sidecar's keys as committed in examples/compaction/packing_30.json (files
    written before 3D existed; their bytes must not change). Tolerance: exact key lists."""
    p = sp.pack(5, D_MIN, D_MAX, seed=0)
    _, json_path = sp.write_packing(p, tmp_path / "p.csv")
    committed = json.loads((EXAMPLES / "packing_30.json").read_text())
    assert list(json.loads(json_path.read_text())) == list(committed)
    assert p.dimension == 2 and p.depth is None and p.csv_text().startswith("x,y,diameter\n")


def test_the_scenario_loader_refuses_a_3d_packing(tmp_path, spheres30):
    """Reference: the MPM runs 2D scenarios only (issue 15's core is not done), so a [packing] file with
    a z column is refused by the scenario loader, before any grain is checked or made. Tolerance:
    exact — one problem, on packing.file, with the message PACKING_3D."""
    csv_path, _ = sp.write_packing(spheres30, tmp_path / "spheres.csv")
    raw = {
        "time": {"dt": 1e-7, "end": 1e-6},
        "discretisation": {"cell_size": 5e-4},
        "material": [{"name": "rubber", "model": "neo_hookean", "lambda": 100e6, "mu": 1.5e6, "density": 990}],
        "packing": {"file": str(csv_path), "material": "rubber"},
        "wall": [{"name": "bottom", "point": [0.0, 0.0], "normal": [0, 1]}],
    }
    with pytest.raises(ScenarioError) as info:
        load_scenario(raw)
    assert info.value.problems == [("packing.file", str(csv_path), f"packing file {csv_path} is {PACKING_3D}")]
    assert "a 3D packing (z column); softgrain runs 2D scenarios only until issue 15's core is done" in str(info.value)


# --------------------------------------------------------------------------- (4) the option
@pytest.mark.parametrize("value", [1, 4, 0, -3, 2.0, 3.5, "3", True, None])
def test_invalid_dimension_names_the_parameter(value, monkeypatch):
    """Reference: validate_parameters (dimension an integer in DIMENSIONS = (2, 3)). Tolerance: exact —
    one problem, key ``dimension``, the value given, raised before any sampling."""
    monkeypatch.setattr(sp.protocol, "sample_diameters", lambda *a, **k: pytest.fail("work before validation"))
    with pytest.raises(ScenarioError) as info:
        sp.pack(10, D_MIN, D_MAX, dimension=value)
    (key, given, allowed), = info.value.problems
    assert key == "dimension" and (given is value or given == value) and "2" in allowed and "3" in allowed


@pytest.mark.parametrize("value", ["4", "x", "1", "2.0", "", "3e0"])
def test_command_line_refuses_a_bad_dimension(value, tmp_path, capsys):
    """Reference: `softgrain pack --dimension {2,3}`. Tolerance: exact — exit status 2, one error naming
    --dimension, the value as typed and what is allowed (the header line of ParameterError and one line
    for the option), and nothing written."""
    code = cli.main(["pack", "-n", "5", "--dimension", value, "-o", str(tmp_path / "p.csv")])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2, err
    assert err[0] == "softgrain: invalid command-line options in softgrain pack:"
    assert err[1].strip().startswith(f"--dimension = {value!r}: the dimension must be 2") and "or 3" in err[1]
    assert list(tmp_path.iterdir()) == []


def test_command_line_packs_spheres(tmp_path, capsys):
    """Reference: `softgrain pack --dimension 3`. Tolerance: exact — exit status 0, the CSV's header
    x,y,z,diameter, the JSON's dimension 3 and n, and a box of three sides in the summary."""
    parser = argparse.ArgumentParser()
    cli.add_pack_arguments(parser)
    out = tmp_path / "p.csv"
    assert cli.run_pack(parser.parse_args(["-n", "8", "--seed", "2", "--dimension", "3", "-o", str(out)])) == 0
    assert out.read_text().startswith("x,y,z,diameter\n")
    meta = json.loads(out.with_suffix(".json").read_text())
    assert (meta["dimension"], meta["n"]) == (3, 8)
    summary = capsys.readouterr().err
    assert summary.count(" x ") >= 2 and "packed 8 grains" in summary
