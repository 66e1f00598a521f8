"""softgrain: packings of soft grains — implicit finite-strain MPM grains
coupled by Contact Dynamics (Nezamabadi et al., CPC 237, 2019).

Typical notebook use::

    import softgrain
    scenario = softgrain.load_scenario("examples/single_grain/demo.toml", ["time.dt=2e-7"])
    series = softgrain.run(scenario)          # dict of numpy arrays, one per column
"""

from . import network
from .config import Scenario, load_scenario
from .errors import OutputError, ScenarioError, SoftgrainError, SolverError
from .simulation import Simulation, run, series_columns

__all__ = [
    "OutputError", "Scenario", "ScenarioError", "Simulation", "SoftgrainError", "SolverError",
    "load_scenario", "network", "run", "series_columns",
]  # fmt: skip
