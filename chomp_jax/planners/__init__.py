"""Planners: CHOMP and STOMP behind one protocol (``chomp_jax.planners.base.Planner``).

``PLANNERS`` is the one table of planner classes by name; configs, the CLI and the schema
read it. A new planner is a class implementing the protocol, added here.
"""

from chomp_jax.planners.chomp import Chomp
from chomp_jax.planners.stomp import Stomp

PLANNERS: dict[str, type] = {"chomp": Chomp, "stomp": Stomp}
"""Planner classes by their config name."""

__all__ = ["PLANNERS", "Chomp", "Stomp"]
