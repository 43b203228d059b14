"""Fault injection: what can go wrong on the simulated chain, when, and to which servo.

A :class:`Faults` value is plain data; the chain applies it on its clock with one seeded
random stream per servo (and one for the wire), so the same seed and the same sequence of
instructions give the same run, byte for byte.

Grammar of ``Faults.parse(spec)`` (the ``--faults SPEC`` string)::

    SPEC   := ITEM ("," ITEM)*            whitespace is ignored; "" means no faults
    ITEM   := [BUS ":"] (RATE | EVENT)    BUS: a [[buses]] name; none = every bus
    RATE   := RKIND "=" NUMBER [":" IDS] [WINDOW]
    RKIND  := "drop" | "corrupt" | "latency" | "jitter"
    EVENT  := EKIND "=" IDS WINDOW
    EKIND  := "silent" | "overload" | "overheat" | "voltage" | "stall"
    IDS    := ID ("+" ID)* | "*"             servo IDs (0-252); "*" = every servo
    WINDOW := "@" START ["-" END]            seconds since the chain was built; no END = forever

Meaning (a RATE without IDS applies to every servo; without WINDOW, all the time; an ITEM
without BUS to every bus of the robot):

``drop=P``
    Each status packet (or each servo's part of a fast-read frame) is lost with
    probability P.
``corrupt=P``
    Each byte a servo sends has probability P of one flipped bit; without IDS the same
    applies to every instruction byte on the wire (the servos then see a CRC error).
``latency=S`` / ``jitter=S``
    Every reply starts S seconds later / a further uniform [0, S) seconds later.
``silent=IDS@A-B``
    The servo neither hears nor answers in [A, B), as if its cable were pulled; it keeps
    its state and answers again from B.
``overload=IDS@A``
    Hardware Error Status gets the overload bit at A (latched until reboot; in the
    default Shutdown mask, so torque drops).
``overheat=IDS@A[-B]``
    The winding temperature reads Temperature Limit + 5 °C in [A, B): overheating error.
``voltage=IDS@A[-B]``
    The input voltage sags below Min Voltage Limit in [A, B): input-voltage error (alert
    only with the default Shutdown mask).
``stall=IDS@A[-B]``
    An obstacle blocks the shaft in [A, B); a servo that keeps pushing against it draws
    high current and raises overload after about a second (see ``sim.dynamixel.servo``).

Examples
--------
>>> f = Faults.parse("drop=0.02,silent=3@1.0-2.0,overload=2@1.5,latency=0.001:4+5@0.5")
>>> f.probability("drop", 1, 0.0)
0.02
>>> f.active("silent", 3, 1.5), f.active("silent", 3, 2.0)
(True, False)
>>> f.delay(4, 0.6), f.delay(4, 0.4), f.delay(1, 0.6)
(0.001, 0.0, 0.0)
>>> str(Faults.parse(str(f))) == str(f)
True

On a robot with ``[[buses]]``, ``BUS:`` sends an item to one bus only (IDS are that bus's
servo IDs); :meth:`Faults.for_bus` is what that bus's chain gets:

>>> g = Faults.parse("left_follower:silent=3@1.0-2.0,drop=0.01")
>>> str(g.for_bus("left_follower")), str(g.for_bus("right_follower")), g.buses
('drop=0.01,silent=3@1.0-2.0', 'drop=0.01', ('left_follower',))
"""

from __future__ import annotations

import math
import random
import re
from dataclasses import dataclass, replace

from sim.errors import FaultSpecError
from trajectory.config_model import BUS_NAME_RE

__all__ = ["EVENT_KINDS", "RATE_KINDS", "EventFault", "Faults", "RateFault", "fault_rng"]

RATE_KINDS = ("drop", "corrupt", "latency", "jitter")
EVENT_KINDS = ("silent", "overload", "overheat", "voltage", "stall")

_NUM = r"[0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?"
_IDS = r"\*|[0-9]+(?:\+[0-9]+)*"
_WINDOW = rf"@(?P<start>{_NUM})(?:-(?P<end>{_NUM}))?"
_RATE_RE = re.compile(rf"(?P<kind>[a-z]+)=(?P<value>{_NUM})(?::(?P<ids>{_IDS}))?(?:{_WINDOW})?$")
_EVENT_RE = re.compile(rf"(?P<kind>[a-z]+)=(?P<ids>{_IDS}){_WINDOW}$")
_NEGATIVE_RE = re.compile(rf"[a-z]+=-{_NUM}(?:[:@]|$)")
_RATE_RULE = {
    "drop": "drop is a probability in [0, 1]",
    "corrupt": "corrupt is a probability in [0, 1]",
    "latency": "latency is a delay in seconds, >= 0",
    "jitter": "jitter is a delay in seconds, >= 0",
}


def _fmt(x: float) -> str:
    return repr(float(x)) if not float(x).is_integer() else f"{x:.1f}"


def _fmt_ids(ids: frozenset[int] | None) -> str:
    return "*" if ids is None else "+".join(str(i) for i in sorted(ids))


def _fmt_window(start: float, end: float) -> str:
    if start == 0.0 and math.isinf(end):
        return ""
    return f"@{_fmt(start)}" + ("" if math.isinf(end) else f"-{_fmt(end)}")


@dataclass(frozen=True)
class RateFault:
    """A probability or a delay applied to each reply (or byte) of some servos (of one
    bus, ``bus``, or of every bus when None)."""

    kind: str
    value: float
    ids: frozenset[int] | None = None
    start: float = 0.0
    end: float = math.inf
    bus: str | None = None

    def applies(self, servo_id: int, t: float) -> bool:
        """Whether it applies to ``servo_id`` at time ``t`` (s)."""
        return (self.ids is None or servo_id in self.ids) and self.start <= t < self.end

    def __str__(self) -> str:
        ids = "" if self.ids is None else ":" + _fmt_ids(self.ids)
        body = f"{self.kind}={self.value!r}{ids}{_fmt_window(self.start, self.end)}"
        return body if self.bus is None else f"{self.bus}:{body}"


@dataclass(frozen=True)
class EventFault:
    """A condition imposed on some servos (of one bus, ``bus``, or of every bus when None)
    during a time window."""

    kind: str
    ids: frozenset[int] | None
    start: float
    end: float = math.inf
    bus: str | None = None

    def applies(self, servo_id: int, t: float) -> bool:
        """Whether it holds for ``servo_id`` at time ``t`` (s)."""
        return (self.ids is None or servo_id in self.ids) and self.start <= t < self.end

    def __str__(self) -> str:
        body = f"{self.kind}={_fmt_ids(self.ids)}@{_fmt(self.start)}" + (
            "" if math.isinf(self.end) else f"-{_fmt(self.end)}"
        )
        return body if self.bus is None else f"{self.bus}:{body}"


def _parse_ids(text: str | None, item: str) -> frozenset[int] | None:
    if text is None or text == "*":
        return None
    ids = frozenset(int(x) for x in text.split("+"))
    bad = [i for i in ids if i > 252]
    if bad:
        raise FaultSpecError(f"fault {item!r}: servo ID {bad[0]} is out of range 0-252")
    return ids


@dataclass(frozen=True)
class Faults:
    """A set of faults to inject (see the module docstring for the grammar).

    Parameters
    ----------
    rates : tuple of RateFault
    events : tuple of EventFault
    """

    rates: tuple[RateFault, ...] = ()
    events: tuple[EventFault, ...] = ()

    @classmethod
    def parse(cls, spec: str) -> Faults:
        """Parse a ``--faults`` string; raise :class:`FaultSpecError` naming the bad item."""
        rates: list[RateFault] = []
        events: list[EventFault] = []
        for item in "".join(spec.split()).split(","):
            if not item:
                continue
            bus, raw = _bus_of(item)
            kind = raw.split("=", 1)[0]
            if kind in RATE_KINDS:
                m = _RATE_RE.match(raw)
                if m is None:
                    if _NEGATIVE_RE.match(raw):
                        raise FaultSpecError(f"fault {item!r}: {_RATE_RULE[kind]}")
                    a, b = ("0.02", "0.1") if kind in ("drop", "corrupt") else ("0.001", "0.002")
                    raise FaultSpecError(
                        f"fault {item!r}: expected {kind}=NUMBER[:IDS][@START[-END]], "
                        f"e.g. {kind}={a} or {kind}={b}:3+4@1.0-2.0"
                    )
                value = float(m["value"])
                if kind in ("drop", "corrupt") and not 0.0 <= value <= 1.0:
                    raise FaultSpecError(f"fault {item!r}: {_RATE_RULE[kind]}")
                ids, window = _parse_ids(m["ids"], item), _window(m, item)
                rates.append(RateFault(kind, value, ids, *window, bus=bus))
            elif kind in EVENT_KINDS:
                m = _EVENT_RE.match(raw)
                if m is None:
                    raise FaultSpecError(
                        f"fault {item!r}: expected {kind}=IDS@START[-END], e.g. {kind}=3@1.0-2.0"
                    )
                ids, window = _parse_ids(m["ids"], item), _window(m, item)
                events.append(EventFault(kind, ids, *window, bus=bus))
            else:
                known = ", ".join(RATE_KINDS + EVENT_KINDS)
                raise FaultSpecError(f"fault {item!r}: unknown kind {kind!r}; known kinds: {known}")
        return cls(tuple(rates), tuple(events))

    def __bool__(self) -> bool:
        return bool(self.rates or self.events)

    @property
    def buses(self) -> tuple[str, ...]:
        """The bus names items are addressed to (``BUS:``), sorted; empty when none is."""
        named = [r.bus for r in self.rates] + [e.bus for e in self.events]
        return tuple(sorted({bus for bus in named if bus is not None}))

    def for_bus(self, name: str) -> Faults:
        """The faults of bus ``name``'s chain: the items without ``BUS:`` and those
        addressed to ``name`` (no longer addressed: the chain is that bus)."""
        return Faults(
            tuple(replace(r, bus=None) for r in self.rates if r.bus in (None, name)),
            tuple(replace(e, bus=None) for e in self.events if e.bus in (None, name)),
        )

    def __str__(self) -> str:
        return ",".join([str(r) for r in self.rates] + [str(e) for e in self.events])

    def probability(self, kind: str, servo_id: int, t: float) -> float:
        """Combined probability of ``drop`` or ``corrupt`` for ``servo_id`` at ``t``."""
        q = 1.0
        for r in self.rates:
            if r.kind == kind and r.applies(servo_id, t):
                q *= 1.0 - r.value
        return 1.0 - q

    def wire_corruption(self, t: float) -> float:
        """Per-byte corruption probability of instruction bytes (unscoped ``corrupt``)."""
        q = 1.0
        for r in self.rates:
            if r.kind == "corrupt" and r.ids is None and r.start <= t < r.end:
                q *= 1.0 - r.value
        return 1.0 - q

    def delay(self, servo_id: int, t: float, rng: random.Random | None = None) -> float:
        """Extra reply delay (s) for ``servo_id`` at ``t``: latency plus a jitter draw."""
        total = 0.0
        for r in self.rates:
            if r.applies(servo_id, t):
                if r.kind == "latency":
                    total += r.value
                elif r.kind == "jitter" and rng is not None:
                    total += rng.random() * r.value
        return total

    def active(self, kind: str, servo_id: int, t: float) -> bool:
        """Whether an event of ``kind`` holds for ``servo_id`` at time ``t``."""
        return any(e.kind == kind and e.applies(servo_id, t) for e in self.events)

    def onsets(self, kind: str, servo_id: int) -> tuple[float, ...]:
        """Start times of events of ``kind`` that concern ``servo_id``."""
        return tuple(
            sorted(
                e.start
                for e in self.events
                if e.kind == kind and (e.ids is None or servo_id in e.ids)
            )
        )


def _bus_of(item: str) -> tuple[str | None, str]:
    """``(bus, rest)`` of an ITEM: its ``BUS:`` prefix (None without one) and the fault."""
    head = item.split("=", 1)[0]
    if ":" not in head:
        return None, item
    bus, rest = item.split(":", 1)
    if not BUS_NAME_RE.fullmatch(bus):  # the config's rule for [[buses]] names
        raise FaultSpecError(
            f"fault {item!r}: {bus!r} is not a bus name (BUS:ITEM, e.g. left:drop=0.02; a bus "
            "name is a letter or '_', then letters, digits, '_' or '-')"
        )
    return bus, rest


def _window(m: re.Match[str], raw: str) -> tuple[float, float]:
    start = float(m["start"]) if m["start"] is not None else 0.0
    end = float(m["end"]) if m["end"] is not None else math.inf
    if end <= start:
        raise FaultSpecError(f"fault {raw!r}: window end {end} must be after start {start}")
    return start, end


def fault_rng(seed: int, stream: str) -> random.Random:
    """The deterministic random stream ``stream`` (e.g. ``"servo:3"``) of run ``seed``."""
    return random.Random(f"hermite-sim:{seed}:{stream}")
