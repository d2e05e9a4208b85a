"""Who acts for a side: driver specs, drivers, baselines, networks and policy files."""

from swarm_marl.core.sides import SIDES

__all__ = ["SIDES"]
