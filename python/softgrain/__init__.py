"""softgrain: packings of soft grains — implicit finite-strain MPM grains
coupled by Contact Dynamics (Nezamabadi et al., CPC 237, 2019).

Typical notebook use::

    import softgrain
    scenario = softgrain.load_scenario("examples/single_grain/demo.toml", ["time.dt=2e-7"])
    series = softgrain.run(scenario)          # dict of numpy arrays, one per column
"""

from . import network
from .config import Scenario, load_scenario
from .errors import CheckpointError, OutputError, ScenarioError, SoftgrainError, SolverError
from .measures import series_columns
from .simulation import Simulation, StopRequest, run, stop_on_signals

__all__ = [
    "CheckpointError", "OutputError", "Scenario", "ScenarioError", "Simulation", "SoftgrainError", "SolverError",
    "StopRequest", "load_scenario", "network", "run", "series_columns", "stop_on_signals",
]  # fmt: skip
