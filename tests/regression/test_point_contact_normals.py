"""Point contacts with per-node normals (`solver.contact_normal = "node"`) once
reversed: a point's normal, the grains' mass-gradient difference d interpolated
over the shared nodes of its stencil, can point from α to β where those nodes lie
deep in both grains, and a reversed row holds the two grains together instead of
apart. `examples/compaction/small.toml` with point contacts and node normals then
stalled its contact iteration from 0.12 ms on (54 retries down to 1 ns steps, then
failed at 0.129 ms; at its last good step 10 of its 40 pair contacts pointed
against the line of the grains' centres, cosine down to −0.9997). A point's normal
that faces away from its pair's summed d is now replaced by that one
(`contact::pairs::pair_contacts`).

Reference: for convex grains a contact normal points from β to α, so it has a
positive component along the line from β's centre to α's."""

import numpy as np

from softgrain.config import load_scenario
from softgrain.simulation import Simulation
from ..conftest import ROOT

END = 1.5e-4  # s: past the 0.129 ms where the reversed rows made the run fail


def test_point_contacts_with_node_normals_point_from_beta_to_alpha():
    sets = ["solver.contact_detection=point", "solver.contact_normal=node", f"time.end={END!r}",
            "stop.phi=0.99", "output.vtk_every=0", "solver.threads=1"]  # fmt: skip
    sim = Simulation(load_scenario(ROOT / "examples" / "compaction" / "small.toml", sets))
    rows: list[dict] = []
    sim.run([lambda _s, row: rows.append(row)])
    assert rows[-1]["time"] >= END * (1 - 1e-9)
    assert rows[-1]["retries"] == 0, f"{rows[-1]['retries']} steps retried"
    contacts, points = sim.model.contacts(), sim.model.points()
    grains = points["grain_id"]
    centres = np.array([points["x"][grains == g].mean(axis=0) for g in range(grains.max() + 1)])
    pair = contacts["beta_grain"] >= 0
    assert pair.sum() > 10, "the run should have pressed its grains together"
    alpha, beta = contacts["alpha"][pair], contacts["beta_grain"][pair]
    line = centres[alpha] - centres[beta]
    cosines = np.einsum("ij,ij->i", contacts["normal"][pair], line) / np.linalg.norm(line, axis=1)
    assert cosines.min() > 0.0, f"normals against the centre line: {np.sort(cosines)[:5]}"
