"""Who acts for a side: driver specs, drivers, baselines, networks and policy files.

* `specs`: the driver spec syntax (`external`, `scripted:<name>`, `policy:<path>`,
  `pool:<folder>`) shared by the engine, every view and the CLI;
* `drivers`: what acts for a side the caller does not drive, given a `DriverView`;
* `policies`: frozen policies and pools; `policy_files`: the weights-only policy file;
* `networks`: the actor and critic networks; `baselines`: the heuristic and random
  commanders used as references in every evaluation; `observed_heuristic`: the
  heuristic's plan held to the commander's observation.
"""

from swarm_marl.core.sides import SIDES
from swarm_marl.sides.baselines import COMMANDERS, HeuristicCommander, RandomCommander
from swarm_marl.sides.drivers import Driver, DriverView, make_driver
from swarm_marl.sides.observed_heuristic import ObservedHeuristicCommander
from swarm_marl.sides.policies import FrozenPolicy, read_pool
from swarm_marl.sides.policy_files import CheckpointError, load_policy_file, save_policy
from swarm_marl.sides.specs import SideSpec, parse_side_spec

__all__ = [
    "COMMANDERS",
    "SIDES",
    "CheckpointError",
    "Driver",
    "DriverView",
    "FrozenPolicy",
    "HeuristicCommander",
    "ObservedHeuristicCommander",
    "RandomCommander",
    "SideSpec",
    "load_policy_file",
    "make_driver",
    "parse_side_spec",
    "read_pool",
    "save_policy",
]
