"""The summary of one mapping run: what `skyscout run` writes to OUT/summary.json and prints with --json.

The keys and their meaning are a contract (DESIGN.md, "Command line"); experiment harnesses,
the README's table and tests read them. One frozen dataclass holds them, in the contract's
order, with SI units in the names where the contract has them. ``efficiency`` is derived
here, once, from ``bound_s`` and ``mapping_time_s``, so no writer can get it inconsistent.
Rejected: a free-form dict assembled by the launcher, where a typo in a key would only show
up in whatever reads the file.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

SUMMARY_KEYS = ("world", "agents", "complete", "mapping_time_s", "coverage", "accuracy", "collisions",
                "distance_m", "team_bytes", "bound_s", "efficiency", "wall_s", "realtime_factor")


class SummaryError(ValueError):
    """A summary that cannot be read back (missing or unknown key, wrong type)."""


@dataclass(frozen=True)
class Summary:
    """One run's result.

    ``complete``: every agent said ``done`` (the team's agreed end of mapping) or was lost to a
    crash before it, and not all were lost. ``mapping_time_s``: sim seconds from the first
    take-off to the team's done (when the run is not ``complete``, to the moment it was stopped).
    ``coverage``/``accuracy`` in [0, 1] from the referee. ``collisions``: vehicles the SITL
    reported crashed. ``distance_m``: flown per agent (index = agent id) over the mapping time.
    ``team_bytes``: bytes the team put on Zenoh (state, intent, map, msg) as an observer received
    them. ``bound_s``: the physical lower bound on the mapping time. ``wall_s``: the launcher's
    whole run; ``realtime_factor``: sim seconds per wall second while the SITL ran.
    """

    world: str
    agents: int
    complete: bool
    mapping_time_s: float
    coverage: float
    accuracy: float
    collisions: int
    distance_m: tuple[float, ...]
    team_bytes: int
    bound_s: float
    wall_s: float
    realtime_factor: float

    @property
    def efficiency(self) -> float:
        return _efficiency(self.bound_s, self.mapping_time_s, self.complete)

    def as_dict(self) -> dict[str, Any]:
        """The contract's keys in its order, floats rounded to what the measurement resolves."""
        values = asdict(self)
        rounded = {"mapping_time_s": 1, "coverage": 4, "accuracy": 4, "bound_s": 1, "wall_s": 1,
                   "realtime_factor": 2}
        for key, digits in rounded.items():
            values[key] = round(float(values[key]), digits)
        # from the rounded times, so that a summary read back from its file says the same
        mapping_s = values["mapping_time_s"]
        values["efficiency"] = round(_efficiency(values["bound_s"], mapping_s, self.complete), 3)
        values["distance_m"] = [round(float(d), 1) for d in self.distance_m]
        return {key: values[key] for key in SUMMARY_KEYS}

    def to_json(self) -> str:
        """One line of JSON (the last stdout line of `skyscout run --json`)."""
        return json.dumps(self.as_dict(), separators=(", ", ": "))

    def write(self, path: Path) -> Path:
        path.write_text(json.dumps(self.as_dict(), indent=2) + "\n")
        return path


def _efficiency(bound_s: float, mapping_time_s: float, complete: bool) -> float:
    """bound_s ÷ mapping_time_s; 0 for a map not completed (the bound is the time to finish it:
    a run stopped at 400 s would otherwise score 10) or when nothing was flown."""
    return bound_s / mapping_time_s if complete and mapping_time_s > 0 else 0.0


def summary_from_dict(data: Any, source: str = "<summary>") -> Summary:
    """Read a summary back (e.g. from summary.json or a --json line); ``efficiency`` is recomputed."""
    if not isinstance(data, dict):
        raise SummaryError(f"{source}: not a JSON object")
    missing = [key for key in SUMMARY_KEYS if key not in data]
    unknown = sorted(set(data) - set(SUMMARY_KEYS))
    if missing or unknown:
        raise SummaryError(f"{source}: missing keys {missing}, unknown keys {unknown}")
    values: dict[str, Any] = {}
    for f in fields(Summary):
        value = data[f.name]
        if f.name == "distance_m":
            if not isinstance(value, list) or not all(_is_number(v) for v in value):
                raise SummaryError(f"{source}: distance_m = {value!r}: must be a list of numbers")
            value = tuple(float(v) for v in value)
        elif f.type in ("int", "bool", "str"):
            kind = {"int": int, "bool": bool, "str": str}[f.type]
            if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
                raise SummaryError(f"{source}: {f.name} = {value!r}: must be {f.type}")
        elif not _is_number(value):
            raise SummaryError(f"{source}: {f.name} = {value!r}: must be a finite number")
        values[f.name] = value
    return Summary(**values)


def read_summary(path: Path) -> Summary:
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise SummaryError(f"{path}: cannot read summary: {error}") from error
    return summary_from_dict(data, str(path))


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
