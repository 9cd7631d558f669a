"""Validated configuration of the communication model: jamming zones and ``CommConfig``.

Layer 0 beside :mod:`swarm_env.parameters` (which merges :data:`COMM_RANGES` into its
``RANGES`` and takes :class:`JamEvent` for ``StrikeConfig.jamming``) and
:mod:`swarm_env.config` (``EnvConfig.comm``); the rules are those of
:mod:`swarm_env.validation`. What the model does with these numbers is
:mod:`swarm_env.sim.comm`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from swarm_env.validation import (
    PlainFields,
    Range,
    check_bool,
    check_int,
    check_real,
    check_vector,
)

MAX_LATENCY = 50  # control steps one hop may take (5 s at the default control_dt)
MAX_HOLD = 1000  # control steps a received message may be used
MAX_KNOWLEDGE_UAVS = 1024
"""Most UAVs of a swarm whose relayed knowledge is tracked (``CommConfig.knowledge`` or
``observation="local"``): every UAV keeps a table of every slot, N x N entries per swarm."""

COMM_RANGES: dict[str, Range] = {
    "JamEvent.time": Range(0.0, None, "s"),
    "JamEvent.duration": Range(0.0, None, "s", low_open=True),
    "JamEvent.centre": Range(-1e7, 1e7, "m"),
    "JamEvent.radius": Range(0.0, 1e6, "m", low_open=True),
    "JamEvent.velocity": Range(-1000.0, 1000.0, "m/s"),
    "CommConfig.packet_loss": Range(0.0, 1.0, high_open=True),
    "CommConfig.sensing_radius": Range(0.0, 1e6, "m", low_open=True),
}
"""The accepted ranges of the fields here (part of ``swarm_env.parameters.RANGES``)."""


@dataclass(frozen=True)
class JamEvent(PlainFields):
    """A jamming zone (one ``StrikeConfig.jamming`` entry): every link with an end inside
    it carries nothing while it is active.

    Active for ``time <= t < time + duration`` (s, checked at control steps like the
    schedule); a disc of ``radius`` m (horizontal distance to its centre) whose centre is
    ``centre`` (x, y) m in the world at ``time`` and moves at ``velocity`` (vx, vy) m/s:
    zero keeps it fixed in the world, the formation velocity keeps it over the same part
    of the formation.
    """

    time: float
    duration: float
    centre: tuple[float, float]
    radius: float
    velocity: tuple[float, float] = (0.0, 0.0)

    def validate(self, owner: str = "JamEvent") -> JamEvent:
        """Check every field against its range (``owner`` names it in messages); return self."""
        for name in ("time", "duration", "radius"):
            check_real(owner, name, getattr(self, name), **COMM_RANGES[f"JamEvent.{name}"].bounds)
        check_vector(owner, "centre", self.centre, 2, labels="x, y",
                     **COMM_RANGES["JamEvent.centre"].bounds)
        check_vector(owner, "velocity", self.velocity, 2, labels="vx, vy",
                     **COMM_RANGES["JamEvent.velocity"].bounds)
        return self

    def centre_at(self, t: float) -> tuple[float, float]:
        """The zone's centre (x, y) m at time ``t`` s."""
        return (self.centre[0] + self.velocity[0] * (t - self.time),
                self.centre[1] + self.velocity[1] * (t - self.time))


JAM_FIELDS = tuple(f.name for f in dataclasses.fields(JamEvent))


def jam_event(value: Any) -> Any:
    """A JamEvent from a JamEvent, a dict of its fields or a 4- or 5-tuple; anything else
    (or a dict with unknown keys) as given, for ``validate()`` to reject."""
    if isinstance(value, JamEvent):
        return value
    if isinstance(value, dict) and set(value) <= set(JAM_FIELDS) and \
            {"time", "duration", "centre", "radius"} <= set(value):
        return JamEvent(**value)
    if isinstance(value, (list, tuple)) and len(value) in (4, 5):
        return JamEvent(*value)
    return value


@dataclass(frozen=True)
class CommConfig(PlainFields):
    """The communication model of the links (``EnvConfig.comm``; docs/env.md).

    Every alive UAV sends one message per control step to each grid neighbour it is meant
    to talk to (its position, velocity, slot and, with ``knowledge``, its knowledge table).
    Over a link whose channel carries (``EnvConfig.comm_radius``, jamming zones) a message
    is lost with probability ``packet_loss`` (drawn per directed link and step from the
    swarm's seed), else it arrives ``latency`` control steps after it was sent. A UAV uses
    a neighbour's last message for ``hold`` steps after it arrived (0: only in the step it
    arrived), its position dead-reckoned to the present. The defaults are perfect links:
    every consumer sees exactly the sim's links and states.
    """

    packet_loss: float = 0.0  # probability a message over one directed link is lost
    latency: int = 0  # control steps one hop takes (0: within the step)
    hold: int = 0  # steps a neighbour's last message is used after it arrived
    sensing_radius: float | None = None  # m, horizontal; None: 1.2 x spacing
    knowledge: bool = False  # track the relayed slot-owner tables (forced by "local")

    def validate(self) -> CommConfig:
        """Check every field against its range; return self."""
        owner = "CommConfig"
        check_real(owner, "packet_loss", self.packet_loss,
                   **COMM_RANGES["CommConfig.packet_loss"].bounds)
        check_int(owner, "latency", self.latency, low=0, high=MAX_LATENCY)
        check_int(owner, "hold", self.hold, low=0, high=MAX_HOLD)
        check_real(owner, "sensing_radius", self.sensing_radius, optional=True,
                   **COMM_RANGES["CommConfig.sensing_radius"].bounds)
        check_bool(owner, "knowledge", self.knowledge)
        return self

    def sensing_range(self, spacing: float) -> float:
        """The sensing radius in metres: ``sensing_radius``, or 1.2 x ``spacing``."""
        return 1.2 * spacing if self.sensing_radius is None else float(self.sensing_radius)

    @property
    def perfect(self) -> bool:
        """No loss, no latency, no hold: every consumer sees the sim's links and states."""
        return self.packet_loss == 0 and self.latency == 0 and self.hold == 0


def perfect_link_violations(comm: CommConfig, observation: str) -> list[tuple[str, Any, Any]]:
    """What a backend with the perfect links only (torch) cannot do: (field, the value it
    needs, the value given) for each ``comm`` field off its default and a non-global
    ``observation``."""
    defaults = CommConfig()
    out = [(f"comm.{name}", getattr(defaults, name), getattr(comm, name))
           for name in ("packet_loss", "latency", "hold", "knowledge")
           if getattr(comm, name) != getattr(defaults, name)]
    if observation != "global":
        out.append(("observation", "global", observation))
    return out


COMM_FIELD_DOCS: dict[str, str] = {
    "packet_loss": "probability that one message over one directed link is lost, drawn "
                   "independently per directed link and control step from the swarm's seed",
    "latency": f"control steps one hop takes (at most {MAX_LATENCY}); 0: within the step, "
               "and relayed knowledge floods the linked part of the swarm in that step",
    "hold": f"control steps a neighbour's last message is used after it arrived (at most "
            f"{MAX_HOLD}; 0: only in the step it arrived), dead-reckoned to the present",
    "sensing_radius": "horizontal range (m) within which a UAV senses which UAV holds a "
                      "slot (None: 1.2 x spacing: its own slot and its 4 grid neighbours)",
    "knowledge": "keep every UAV's relayed table of slot owners (on with "
                 f"observation='local'; at most {MAX_KNOWLEDGE_UAVS} UAVs)",
}
"""One line per :class:`CommConfig` field for the docs' table (tested complete)."""
JAM_FIELD_DOCS: dict[str, str] = {
    "time": "start of the jamming (s): active for time <= t < time + duration",
    "duration": "how long it lasts (s)",
    "centre": "centre (x, y) in the world at `time` (m)",
    "radius": "a link with an end within this horizontal distance of the centre carries "
              "nothing (m)",
    "velocity": "the centre's velocity (vx, vy) (m/s; default 0: fixed in the world; the "
                "formation velocity: fixed over the formation)",
}
"""One line per :class:`JamEvent` field for the docs' table (tested complete)."""


__all__ = ["COMM_FIELD_DOCS", "COMM_RANGES", "JAM_FIELDS", "JAM_FIELD_DOCS", "MAX_HOLD",
           "MAX_KNOWLEDGE_UAVS", "MAX_LATENCY", "CommConfig", "JamEvent", "jam_event",
           "perfect_link_violations"]
