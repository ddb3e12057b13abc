"""What a context asks for, as data: the agent returns commands and never sends them.

A PX4 flight task returns a setpoint and one place sends it; in the same way a CxBR context
returns :class:`Command` values and the companion's executor turns them into MAVLink or Zenoh
traffic. Commands are frozen dataclasses so that a trace can hold them, tests can compare them
and two ticks with the same facts give equal commands. The framework defines only the base:
each mission defines the commands it needs beside its contexts (``companion.missions.mapping``,
``docs/examples/autonomous_car.py``). The rejected alternative, contexts calling a vehicle API,
would make every context need a vehicle to be tested.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any


@dataclass(frozen=True)
class Command:
    """Base of every command; subclasses add fields with units in their names (``alt_m``)."""

    @property
    def kind(self) -> str:
        """The command's type name, as the trace and the ground station show it."""
        return type(self).__name__

    def as_dict(self) -> dict[str, Any]:
        """The command's fields (plain values), for the structured trace."""
        return asdict(self)

    def describe(self) -> str:
        """``Takeoff(alt_m=30.0)``: one readable token for log lines."""
        args = ", ".join(f"{f.name}={getattr(self, f.name)!r}" for f in fields(self))
        return f"{self.kind}({args})"
