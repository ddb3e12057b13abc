"""Operator control: the ground station's requests, and flight modes the companion did not ask for.

A companion flies its vehicle only while nobody else does. Two things take the vehicle away:

- a FIPA ``request`` on ``msg/<id>`` or ``msg/all`` with content ``{"action": A}``, A one of
  ``pause``/``hold`` (hold position), ``rtl``, ``land`` and ``resume`` — what ``skyscout gcs``
  sends beside its MAVLink safety override;
- the autopilot entering RTL outside ReturnToBase/LowBattery (where the mission falls back to it
  when no route home is known), or LAND outside Land: a ground station's override over MAVLink, a
  pilot, or a failsafe.

Either way the CxBR agent is suspended (its contexts stay as they were), nothing more is sent to
the vehicle, and the state says ``operator``; the map keeps learning from the sweeps. ``resume``
lets the agent go on: the held plan gets a new id so that Transit flies it again. The rejected
alternative, letting the mission carry on and re-upload its plan, undid a ground station's RTL
within a second — exactly what a safety override must never meet.

Every request is answered: ``agree`` when acted on, ``refuse`` when it cannot be (``resume``
while nobody holds the vehicle), ``not-understood`` for an unknown action or content.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

from companion.cxbr.agent import Agent, AgentState
from companion.mapping_planner import MappingPlanner
from companion.protocol import FipaMessage, Performative
from companion.team import TeamLink
from companion.vehicle_link import VehicleCommandError, VehicleLink

log = logging.getLogger(__name__)

HOLD_ACTIONS = ("pause", "hold")
VEHICLE_ACTIONS = (*HOLD_ACTIONS, "rtl", "land")
# The autopilot modes the mission commands, and in which contexts: it flies home on its own route
# and falls back to the autopilot's RTL only when the map shows none, and it lands in Land.
COMMANDED_IN = {"RETURN_TO_LAUNCH": ("ReturnToBase", "LowBattery"), "LAND": ("Land",)}


@dataclass(frozen=True)
class Request:
    """An operator request: what is asked, by whom, in which conversation."""

    action: str
    sender: int
    conversation_id: str


class OperatorControl:
    """Yields the vehicle to an operator and takes it back on ``resume``."""

    def __init__(self, own_id: int, link: VehicleLink, team: TeamLink, agent: Agent,
                 planner: MappingPlanner) -> None:
        self.own_id = own_id
        self.link = link
        self.team = team
        self.agent = agent
        self.planner = planner
        self.reason: str | None = None  # why the operator has the vehicle; None while we fly it

    @property
    def in_control(self) -> bool:
        """True while an operator (or a failsafe) has the vehicle."""
        return self.reason is not None

    async def tend(self, now_ms: int) -> None:
        """Answer the requests that arrived and notice modes nobody here commanded."""
        for message in self.team.take_messages():
            await self._answer(message, now_ms)
        mode = self.link.status.flight_mode
        if (not self.in_control and self.link.status.in_air and mode in COMMANDED_IN
                and not set(COMMANDED_IN[mode]) & set(self.agent.active)):
            self._yield(f"the autopilot is in {mode}, which the mission did not command")

    async def _answer(self, message: FipaMessage, now_ms: int) -> None:
        request = parse_request(message)
        if request is None:
            self._reply(message, Performative.NOT_UNDERSTOOD, "expected a request with {'action': ...}",
                        now_ms)
            return
        if request.action == "resume":
            if not self.in_control:
                self._reply(message, Performative.REFUSE, "nobody holds the vehicle", now_ms)
                return
            self._resume(request)
            self._reply(message, Performative.AGREE, "resumed", now_ms)
            return
        try:
            if request.action in HOLD_ACTIONS:
                await self.link.hold()
            elif request.action == "rtl":
                await self.link.return_to_launch()
            else:
                await self.link.land()
        except VehicleCommandError as error:
            self._reply(message, Performative.FAILURE, str(error), now_ms)
            return
        self._yield(f"{request.action} requested by {request.sender}")
        self._reply(message, Performative.AGREE, request.action, now_ms)

    def _yield(self, reason: str) -> None:
        if self.agent.state is AgentState.RUNNING:
            self.agent.suspend()
        self.reason = reason
        log.warning("operator has the vehicle: %s; the mission waits for 'resume'", reason)

    def _resume(self, request: Request) -> None:
        if self.agent.state is AgentState.SUSPENDED:
            self.agent.resume()
        self.planner.renumber()  # Transit flies the held plan again
        log.warning("resumed by %d after: %s", request.sender, self.reason)
        self.reason = None

    def _reply(self, message: FipaMessage, performative: Performative, text: str, now_ms: int) -> None:
        if message.sender == self.own_id:
            return
        self.team.send(FipaMessage(performative, self.own_id, (message.sender,), message.conversation_id,
                                   {"result": text}, now_ms, in_reply_to=message.reply_with))


def parse_request(message: FipaMessage) -> Request | None:
    """The operator request a FIPA message carries, or None when it is not one."""
    content = message.content
    if message.performative is not Performative.REQUEST or not isinstance(content, dict):
        return None
    action = content.get("action")
    if action not in (*VEHICLE_ACTIONS, "resume"):
        return None
    return Request(action, message.sender, message.conversation_id)
