"""The model interface of the time loop (softgrain.model.ModelInterface) is explicit: the
native model and the distributed one both have every member of it, and the distributed one
forwards nothing else to the native model it wraps.

On one rank (a communicator of size 1 that moves bytes in-process) the distributed model
answers every member as the native model of the same scenario does, bit for bit.
"""

import numpy as np

from softgrain import _native
from softgrain.config import load_scenario
from softgrain.model import ModelInterface
from softgrain.parallel.distributed import DistributedModel
from softgrain.simulation import Simulation

from ..conftest import DEMO, ROOT

MEMBERS = [name for name in vars(ModelInterface) if not name.startswith("_")]


def test_the_interface_names_what_the_loop_calls():
    assert MEMBERS == ["time", "step_count", "n_grains", "set_dt", "step", "points", "contacts", "grain_volumes",
                       "grain_volume", "grain_centers", "wall_displacements", "wall_points", "state", "restore"]  # fmt: skip


def test_both_models_have_every_member_and_the_distributed_one_forwards_nothing_else():
    for cls in (_native.Model, DistributedModel):
        assert [m for m in MEMBERS if not hasattr(cls, m)] == [], cls
    assert not hasattr(DistributedModel, "__getattr__")
    assert not hasattr(DistributedModel, "configure")


class _OneRank:
    """An MpiComm of one rank, without MPI."""

    rank, size = 0, 1

    def start(self):
        pass

    def begin_step(self):
        pass

    def end_step(self):
        pass

    def exchange(self, send_to, payloads, recv_from):
        return []

    def allgather(self, payload):
        return [bytes(payload)]

    def gather_objects(self, obj):
        return [obj]


def _same(a, b):
    if isinstance(a, dict):
        assert sorted(a) == sorted(b)
        for k in a:
            _same(a[k], b[k])
    else:
        assert np.array_equal(np.asarray(a), np.asarray(b))


def test_on_one_rank_the_distributed_model_answers_as_the_native_one():
    scenario = load_scenario(DEMO, ["time.end=2e-5"])
    native = Simulation(scenario).model
    sim = Simulation(scenario)
    distributed = DistributedModel(sim._build_model, _OneRank(), native=sim.model)
    assert isinstance(native, ModelInterface) and isinstance(distributed, ModelInterface)
    start = native.state()
    for model in (native, distributed):
        model.set_dt(1e-6, give_up_on_stall=False)
        for _ in range(3):
            report = model.step()
        assert report["newton_iterations"] > 0
    assert (distributed.time, distributed.step_count, distributed.n_grains) == (native.time, native.step_count,
                                                                                 native.n_grains)  # fmt: skip
    for member in ("points", "contacts", "grain_volumes", "grain_volume", "grain_centers", "wall_displacements", "state"):
        _same(getattr(distributed, member)(), getattr(native, member)())
    _same(distributed.wall_points(native.time), native.wall_points(native.time))
    distributed.restore(start)
    native.restore(start)
    assert distributed.step_count == native.step_count == 0
    _same(distributed.state(), native.state())


def test_wall_points_are_the_scenario_walls_moved_by_the_core():
    """The loop's box and stop conditions read the walls' points from the core (`Wall::point_at`):
    each the scenario's point plus its velocity times t, to the bit (one product and one sum)."""
    sim = Simulation(load_scenario(DEMO))
    for t in (0.0, 1.25e-3, 3.0):
        expected = np.array([np.add(w.point, np.multiply(w.velocity, t)) for w in sim.scenario.walls])
        assert np.array_equal(sim.wall_points(t), expected)


def test_grain_centers_are_the_mass_weighted_means_of_the_points():
    """`Model.grain_centers` (`Grain::center`, what the contact files' branch vectors start
    from) against Σ m_p x_p / Σ m_p of each grain's points, computed here from `points()`: the
    same sums in the same order, so to the bit; on the 30 grains of small.toml after a step."""
    model = Simulation(load_scenario(ROOT / "examples" / "compaction" / "small.toml")).model
    model.set_dt(1e-5, give_up_on_stall=False)
    model.step()
    p = model.points()
    expected = []
    for g in range(model.n_grains):
        mine = p["grain_id"] == g
        m, x = p["mass"][mine], p["x"][mine]
        total, moment = 0.0, np.zeros(2)
        for k in range(len(m)):
            total += m[k]
            moment += x[k] * m[k]
        expected.append(moment / total)
    assert np.array_equal(model.grain_centers(), np.array(expected))
