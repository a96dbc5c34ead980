"""Gait commands: the verb table and validation of their JSON arguments (issue 6).

A command is a Zenoh query on ``<prefix>/<id>/cmd/<verb>`` whose payload is a JSON object
of the verb's arguments (an empty payload means ``{}``)::

    gait       {"gait": "trot"}        switch gait (one of the robot's presets)
    speed      {"speed": 0.8}          frequency scale (CommandSpec.speed, × base frequency)
    amplitude  {"amplitude": 0.5}      amplitude scale (CommandSpec.amplitude, × nominal)
    heading    {"heading": 0.3}        yaw reference (CommandSpec.heading, rad)
    walk       {} or {"lease": 2.0}    start walking, optionally with any of gait, speed,
                                       amplitude, heading; with a lease (s) the robot stops
                                       and stands unless some command renews it in time
    renew      {}                      renew the walking lease, change nothing else
    stand, stop, rest, estop, clear, status   {}

This module is pure: it turns bytes into a validated ``(verb, args)`` pair or raises
:class:`CommandError` whose message a person can act on. What the current mode allows
(walking out of ``estop`` without ``clear``) is the service's state machine's business.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from firmware_host.description.suggest import did_you_mean

MAX_PAYLOAD_BYTES = 1024
"""Largest accepted command payload; the biggest valid command is under 100 bytes."""


class CommandError(ValueError):
    """A command that is refused; ``str(err)`` is the reason sent back to the operator."""


@dataclass(frozen=True)
class Range:
    """Closed interval ``[low, high]`` of a numeric argument, in ``unit``."""

    low: float
    high: float
    unit: str

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low <= self.high):
            raise ValueError(f"invalid range [{self.low}, {self.high}]")

    def describe(self) -> str:
        return f"{self.low:g} … {self.high:g} {self.unit}".rstrip()


@dataclass(frozen=True)
class CommandSpec:
    """What one robot accepts: its gait presets and the documented argument ranges."""

    gaits: tuple[str, ...]
    # The controller needs a positive frequency (controllers.locomotion.GaitCommand).
    speed: Range = Range(0.1, 2.0, "× base frequency")
    amplitude: Range = Range(0.0, 1.5, "× nominal amplitude")
    heading: Range = Range(-math.pi, math.pi, "rad")
    lease: Range = Range(0.1, 60.0, "s")

    def __post_init__(self) -> None:
        if not self.gaits or not all(isinstance(g, str) and g for g in self.gaits):
            raise ValueError("CommandSpec.gaits must name at least one gait")


@dataclass(frozen=True)
class _Field:
    """One argument of a verb: ``kind`` is ``"gait"`` or the name of a numeric range."""

    kind: str
    required: bool


VERBS: Mapping[str, Mapping[str, _Field]] = {
    "gait": {"gait": _Field("gait", required=True)},
    "speed": {"speed": _Field("speed", required=True)},
    "amplitude": {"amplitude": _Field("amplitude", required=True)},
    "heading": {"heading": _Field("heading", required=True)},
    "walk": {
        "gait": _Field("gait", required=False),
        "speed": _Field("speed", required=False),
        "amplitude": _Field("amplitude", required=False),
        "heading": _Field("heading", required=False),
        "lease": _Field("lease", required=False),
    },
    "renew": {},
    "stand": {},
    "stop": {},
    "rest": {},
    "estop": {},
    "clear": {},
    "status": {},
}
"""Every verb and its arguments (field name → kind); sorted order is the help order."""


def verb_fields(verb: str) -> tuple[str, ...]:
    """Argument names of ``verb`` (for the operator CLI's bare-value shortcut)."""
    return tuple(VERBS.get(verb, {}))


def check_verb(verb: str) -> Mapping[str, _Field]:
    """The argument table of ``verb`` or :class:`CommandError` listing the known verbs."""
    fields = VERBS.get(verb)
    if fields is None:
        raise CommandError(
            f"unknown verb {verb!r}; known: {', '.join(sorted(VERBS))}"
            + did_you_mean(verb, VERBS)
        )
    return fields


def parse_command(verb: str, payload: bytes, spec: CommandSpec) -> dict[str, Any]:
    """Validate the JSON ``payload`` (bytes, UTF-8) of command ``verb`` against ``spec``.

    Returns the arguments as a new dict (numbers as ``float``); raises
    :class:`CommandError` for an unknown verb, an oversized or non-UTF-8 payload,
    malformed JSON, a non-object, duplicate, unknown or missing fields, a wrong type,
    NaN / infinity, a value outside its range or an unknown gait.
    """
    fields = check_verb(verb)
    document = _decode(payload)
    for name in document:
        if name not in fields:
            allowed = ", ".join(fields) if fields else "none"
            raise CommandError(f"unknown field {name!r} for {verb!r}; allowed fields: {allowed}")
    args: dict[str, Any] = {}
    for name, field in fields.items():
        if name not in document:
            if field.required:
                raise CommandError(f"{verb!r} needs field {name!r} ({_expect(field, spec)})")
            continue
        args[name] = _check_value(name, field, document[name], spec)
    return args


def _decode(payload: bytes) -> dict[str, Any]:
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise CommandError(
            f"payload is {len(payload)} bytes; commands are limited to {MAX_PAYLOAD_BYTES}"
        )
    try:
        text = payload.decode("utf-8")
    except UnicodeDecodeError as err:
        raise CommandError(f"payload is not UTF-8 text ({err.reason} at byte {err.start})") from err
    if not text.strip():
        return {}
    try:
        document = json.loads(text, parse_constant=_reject_constant, object_pairs_hook=_unique)
    except json.JSONDecodeError as err:
        raise CommandError(
            f"payload is not valid JSON: {err.msg} at character {err.pos}; "
            'expected an object such as {"speed": 0.8}'
        ) from err
    if not isinstance(document, dict):
        raise CommandError(
            f"payload must be a JSON object of arguments, got {_json_type(document)}; "
            'e.g. {"speed": 0.8} or {}'
        )
    return document


def _reject_constant(name: str) -> None:
    raise CommandError(f"{name} is not allowed: numbers in a command must be finite")


def _unique(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    document: dict[str, Any] = {}
    for name, value in pairs:
        if name in document:
            raise CommandError(f"field {name!r} is given twice")
        document[name] = value
    return document


def _check_value(name: str, field: _Field, value: object, spec: CommandSpec) -> object:
    if field.kind == "gait":
        if not isinstance(value, str):
            raise CommandError(f"field {name!r} must be a gait name, got {_json_type(value)}")
        if value not in spec.gaits:
            raise CommandError(
                f"unknown gait {value!r}; known: {', '.join(spec.gaits)}"
                + did_you_mean(value, spec.gaits)
            )
        return value
    allowed: Range = getattr(spec, field.kind)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise CommandError(f"field {name!r} must be a number, got {_json_type(value)}")
    try:
        number = float(value)
    except OverflowError:
        number = math.inf
    if not math.isfinite(number):
        raise CommandError(f"field {name!r} must be a finite number, got {str(value)[:40]}")
    if not allowed.low <= number <= allowed.high:
        raise CommandError(f"{name} {number:g} is outside {allowed.describe()}")
    return number


def _expect(field: _Field, spec: CommandSpec) -> str:
    if field.kind == "gait":
        return f"one of {', '.join(spec.gaits)}"
    allowed: Range = getattr(spec, field.kind)
    return f"a number, {allowed.describe()}"


def _json_type(value: object) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"boolean {json.dumps(value)}"
    if isinstance(value, str):
        return f"string {value[:40]!r}"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, dict):
        return "an object"
    return f"{type(value).__name__} {value!r}"
