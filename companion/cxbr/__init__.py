"""Context-Based Reasoning: a small, general framework (pure, no I/O). See docs/cxbr.md.

The names a mission author needs, in one place::

    from companion.cxbr import Agent, Command, Context, ContextSet, Mission, Objective, Sentinel, Step
"""

from companion.cxbr.agent import Agent, AgentState
from companion.cxbr.backward import Answer
from companion.cxbr.clips_engine import ClipsEngine
from companion.cxbr.commands import Command
from companion.cxbr.context import Context, ContextSet, Status, Step, View
from companion.cxbr.loader import MissionSpec, Registry, load_mission
from companion.cxbr.mission import Mission, Objective, Outcome
from companion.cxbr.runner import AgentRunner, ManualClock, MonotonicClock
from companion.cxbr.sentinel import Sentinel
from companion.cxbr.trace import EventKind, Trace, TraceEvent, log_sink

__all__ = [
    "Agent",
    "AgentRunner",
    "AgentState",
    "Answer",
    "ClipsEngine",
    "Command",
    "Context",
    "ContextSet",
    "EventKind",
    "ManualClock",
    "Mission",
    "MissionSpec",
    "MonotonicClock",
    "Objective",
    "Outcome",
    "Registry",
    "Sentinel",
    "Status",
    "Step",
    "Trace",
    "TraceEvent",
    "View",
    "load_mission",
    "log_sink",
]
