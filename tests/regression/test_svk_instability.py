"""Issue 12 §3: a Saint-Venant–Kirchhoff grain that fails a step once its material points
are past the law's loss of stability in compression says so, with the numbers of its state.

The case: examples/single_grain/saint_venant_kirchhoff.toml at h = 2 mm with bilinear shape
functions and the gap rule, quasi-static at Δt = 100 µs with no retry (time.dt_min = time.dt); Newton fails at step 64 (d/D = 0.079)
with 8 of the 316 points past the loss of strong ellipticity. The same settings with
neo_hookean_lambda100.toml fail at step 75 and must not name it."""

import re
from pathlib import Path

import numpy as np
import pytest

from softgrain.config import load_scenario
from softgrain.errors import SolverError
from softgrain.simulation import Simulation
from softgrain.stability import acoustic_minimum

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "single_grain"
SETTINGS = ["discretisation.cell_size=2e-3", "discretisation.shape_functions=bilinear",
            "solver.contact_detection=gap", "time.integrator=quasi_static", "time.dt=1e-4", "time.dt_min=1e-4",
            "stop.wall_displacement=8e-3"]  # fmt: skip


def failed(example: str) -> tuple[Simulation, str]:
    sim = Simulation(load_scenario(EXAMPLES / example, SETTINGS))
    with pytest.raises(SolverError) as failure:
        sim.run()
    return sim, str(failure.value)


def test_svk_failure_names_the_material_instability_from_the_state():
    sim, message = failed("saint_venant_kirchhoff.toml")
    assert "Newton did not converge" in message
    pts = sim.model.points()  # the last good state, the one the message describes
    q = acoustic_minimum(pts["F"], 100e6, 1.5e6)
    lost = int(np.sum(q <= 0))
    assert lost > 0
    found = re.search(r"grain 0 is Saint-Venant–Kirchhoff \(λ = 100 MPa, μ = 1\.5 MPa\), a law that loses "
                      r"stability in compression, and its material points are past it: (\d+) of (\d+) have lost "
                      r"strong ellipticity \(the acoustic tensor's smallest eigenvalue is (-[\d.]+) μ", message)
    assert found, message
    assert int(found[1]) == lost and int(found[2]) == len(q)
    assert float(found[3]) == pytest.approx(q.min() / 1.5e6, abs=0.005)
    assert "at the stretch 0.993 in equibiaxial and 0.632 in uniaxial plane-strain compression" in message
    assert "use neo_hookean for large compression" in message


def test_neo_hookean_failure_does_not_name_it():
    _, message = failed("neo_hookean_lambda100.toml")
    assert "Newton did not converge" in message
    assert "Saint-Venant" not in message and "ellipticity" not in message
