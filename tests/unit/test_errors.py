"""A failed step raises one class per kind of core failure (softgrain.errors), mapped in
one place (crates/py/src/errors.rs): every kind the core has maps to a subclass of
SolverError of its own, no class is left without a kind, and a failure reaches the
caller of Simulation.run with its class and the step's context."""

import inspect
from pathlib import Path

import pytest

from softgrain import _native, errors
from softgrain.config import load_scenario
from softgrain.simulation import Simulation

DEMO = Path(__file__).resolve().parents[2] / "examples" / "single_grain" / "demo.toml"


def test_every_kind_of_core_failure_has_a_class_of_its_own():
    kinds = _native.solver_error_kinds()
    names = [name for name, _ in kinds]
    assert len(set(names)) == len(names) == 11
    for name, message in kinds:
        cls = getattr(errors, name)
        assert issubclass(cls, errors.SolverError) and cls is not errors.SolverError, name
        assert message and cls.__doc__, name
    defined = {n for n, c in inspect.getmembers(errors, inspect.isclass)
               if issubclass(c, errors.SolverError) and c is not errors.SolverError}  # fmt: skip
    assert defined == set(names)


def test_the_model_raises_the_class_of_the_failure():
    scenario = load_scenario(DEMO, ["time.dt=1e-3", "solver.newton_max_iterations=1", "discretisation.cell_size=4e-3"])
    sim = Simulation(scenario)
    sim.model.set_dt(1e-3, give_up_on_stall=False)
    with pytest.raises(errors.NewtonNotConverged, match="Newton did not converge for grain 0 in 1 iterations"):
        sim.model.step()


def test_a_run_that_fails_raises_the_class_of_its_failure_with_the_step(tmp_path):
    """Retries off (time.dt_min = time.dt): the first failure ends the run."""
    sets = ["time.dt=1e-3", "time.dt_min=1e-3", "solver.newton_max_iterations=1", "discretisation.cell_size=4e-3"]
    sim = Simulation(load_scenario(DEMO, sets))
    with pytest.raises(errors.NewtonNotConverged, match=r"^step 1 \(t = 0 to 0\.001 s\) failed: Newton did not"):
        sim.run()


class _Comm:
    """The communicator of a step of two ranks, the other of which failed with ``theirs``."""

    def __init__(self, theirs):
        self.theirs = theirs

    def start(self):
        pass

    begin_step = end_step = start

    def gather_objects(self, mine):
        return [mine, self.theirs]


class _Native:
    def __init__(self, error):
        self.error = error

    def step(self, comm):
        raise self.error


def distributed(mine: Exception, theirs: tuple[str, str]):
    """A DistributedModel whose native step fails with ``mine`` on this rank."""
    from softgrain.parallel.distributed import DistributedModel

    model = object.__new__(DistributedModel)
    model.comm, model.native, model._cache, model._partition = _Comm(theirs), _Native(mine), {}, lambda: None
    return model


def test_under_mpi_every_rank_raises_the_class_and_message_of_the_rank_that_failed():
    newton = ("NewtonNotConverged", "Newton did not converge for grain 3 in 25 iterations")
    told = errors.OtherRankFailed("another rank failed: the step failed on rank(s) [1]")
    with pytest.raises(errors.NewtonNotConverged, match="^Newton did not converge for grain 3 in 25 iterations$"):
        distributed(told, newton).step()
    both = errors.StepTooLarge("a material point would move 1 cells")
    with pytest.raises(errors.StepTooLarge, match="^a material point would move 1 cells$"):
        distributed(both, ("StepTooLarge", str(both))).step()  # the same failure once
    with pytest.raises(errors.OtherRankFailed):  # no rank says why: this rank's own error
        distributed(told, ("OtherRankFailed", str(told))).step()
