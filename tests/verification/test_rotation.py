"""A free disk launched with `angular_velocity`, through the scenario and the outputs.

Reference: conservation of angular momentum. With `discretisation.transfer = "apic"` the
transfers conserve it exactly, and each step takes out the moment of backward Euler's
internal forces (`GrainSystem::internal_moment` in the core), which would otherwise lose
(ωΔt)² = 1.6e-7 of the spin a step (3.2e-5 over this run); the translation's part, m x_c × v_c, is
conserved exactly since linear momentum is. The bound, 1e-10, is round-off: 200 steps of
sums over ~500 points and nodes, and Newton's residual (crates/core/tests/rotation.rs
measures 2e-11 over 100 steps at ωΔt = 0.04). FLIP, which the same column shows losing far
more, is the counter-check that the column and the field measure what the transfer carries.

Case: D = 10 mm, h = 1 mm, ω = 40 rad/s, v = (0.1, 0) m/s, 200 steps of 10 µs."""

import meshio
import numpy as np
import pytest

from softgrain.cli import run_in_directory
from softgrain.config import load_scenario
from softgrain.io import prepare_output_dir, read_series
from softgrain.simulation import Simulation

OMEGA, DT, STEPS, V, RHO = 40.0, 1e-5, 200, 0.1, 990.0
CENTER = (0.0123, 0.0071)


def scenario(transfer: str):
    return load_scenario({
        "time": {"dt": DT, "end": STEPS * DT},
        "discretisation": {"cell_size": 1e-3, "transfer": transfer},
        "material": [{"name": "rubber", "model": "neo_hookean", "lambda": 3e6, "mu": 1.5e6, "density": RHO}],
        "grain": [{"center": list(CENTER), "diameter": 0.01, "material": "rubber", "velocity": [V, 0.0],
                   "angular_velocity": OMEGA}],
        "output": {"every": 50, "vtk_every": STEPS},
    })  # fmt: skip


def spin_loss(transfer: str, tmp_path) -> tuple[float, np.ndarray, float, float]:
    """ΔL / L_c over the run, the last frame's `angular_velocity` field, the grain's
    angular velocity at the start, and the affine part's share of L_c at the start."""
    sim = Simulation(scenario(transfer))
    pts = sim.model.points()
    m, x, b = pts["mass"], pts["x"], pts["B"]
    c = (m[:, None] * x).sum(axis=0) / m.sum()
    affine = np.sum(m * (b[:, 1, 0] - b[:, 0, 1]))
    translation = -m.sum() * c[1] * V  # m x_c × v_c with v_c = (V, 0)
    out = prepare_output_dir(tmp_path / transfer, overwrite=False)
    assert run_in_directory(sim, out, quiet=True) == 0
    L = read_series(out / "series.csv")["angular_momentum"]
    spin = L[0] - translation
    frames = sorted((out / "frames").glob("points_*.vtu"))
    field = meshio.read(frames[-1]).point_data["angular_velocity"]
    return (L[-1] - L[0]) / spin, field, float(pts["angular_velocity"][0]), affine / spin


def test_a_spinning_disk_keeps_its_angular_momentum_and_its_spin(tmp_path):
    loss, field, omega0, share = spin_loss("apic", tmp_path)
    bound = 1e-10
    flip, _, omega0_flip, _ = spin_loss("flip", tmp_path)
    print(f"ΔL/L_c: APIC {loss:+.2e} (bound {bound:.1e}), FLIP {flip:+.2e}")
    # The grain's mean angular velocity is the one launched, exactly as laid out for both
    # transfers (each divides its own angular momentum by its own inertia): round-off.
    assert omega0 == pytest.approx(OMEGA, rel=1e-12) and omega0_flip == pytest.approx(OMEGA, rel=1e-12)
    assert abs(loss) <= bound
    assert abs(flip) > 10 * bound
    assert np.all(field == field[0])  # one value per grain
    # The field fits the point velocities alone; under APIC the affine part B carries the
    # rest of L (here 2.7 %, Σ m tr D over Σ m r²), and how L splits between the two moves
    # with the points' places in their cells: within that share of ω.
    assert 0 < share < 0.05
    assert field[0] == pytest.approx(OMEGA, rel=share + bound)
