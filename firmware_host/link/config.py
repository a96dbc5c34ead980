"""Zenoh configuration of the robot and operator sides (issue 6, "Robot side"; docs/design.md §6).

The robot description's ``[zenoh]`` table (all keys optional)::

    [zenoh]
    mode = "peer"                      # "peer" or "client"
    listen = ["tcp/127.0.0.1:7447"]    # endpoints the robot listens on
    connect = []                       # endpoints it dials (a router, another peer)
    config = "zenoh-secure.json5"      # full Zenoh config file (TLS, auth, access control);
                                       # relative to the description file
    prefix = "gaitd"                   # key prefix: <prefix>/<robot-id>/...
    command_rate = 50                  # commands/s accepted on average (token bucket) ...
    command_burst = 20                 # ... and at once
    [zenoh.telemetry]                  # publish rate per stream, Hz (0 = off)
    joints = 25
    imu = 25
    cpg = 25
    loop = 5
    pose = 25                          # only where the pose is known: gaitd sim

Without a config file gaitd's defaults hold: peer mode, listen on ``tcp/127.0.0.1:7447``
only, no scouting of any kind. With a config file the file decides, except that endpoints
and mode given in the table or on the command line win, and multicast scouting is always
off (a robot is told its peers; it never advertises itself on a LAN by multicast).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from firmware_host.link.errors import LinkConfigError
from firmware_host.link.keys import DEFAULT_PREFIX, STREAMS, RobotKeys, check_prefix

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
DEFAULT_TELEMETRY_HZ: Mapping[str, float] = {
    "joints": 25.0, "imu": 25.0, "cpg": 25.0, "loop": 5.0, "health": 1.0, "pose": 25.0,
}
"""Enough for a live view (``gaitd watch`` redraws at 5 Hz); every tick is in the MCAP
recording. Rates that divide each other put several streams on one tick, where their puts
share one wake-up of Zenoh's transmit task (see :class:`~firmware_host.link.rate.PeriodGate`).
"""
MODES = ("peer", "client")
WAIT_BEFORE_DROP_US = 100
"""How long a DROP put may wait for a full transmit queue (Zenoh's default is 1000 µs)."""

_TABLE_KEYS = (
    "mode", "listen", "connect", "config", "prefix", "command_rate", "command_burst", "telemetry",
)
_ENDPOINT = re.compile(r"^[a-z][a-z0-9-]*/\S+$")
_IP_PROTOCOLS = frozenset({"tcp", "udp", "tls", "quic", "ws"})
_PORT = re.compile(r":(\d{1,5})$")
_RUST_LOCATION = re.compile(r"\s+at /\S+\.rs:\d+\.?")


def zenoh_message(err: Exception) -> str:
    """A Zenoh error message without the Rust source locations it carries."""
    return _RUST_LOCATION.sub("", str(err)).strip()


@dataclass(frozen=True)
class LinkOverrides:
    """Command-line overrides of ``gaitd run`` / ``gaitd sim`` (empty = not given)."""

    robot_id: str | None = None
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    config_file: Path | None = None


@dataclass(frozen=True)
class LinkConfig:
    """Everything the robot side needs to open its session and rate-limit its traffic.

    ``mode``, ``listen`` and ``connect`` are ``None`` where the Zenoh config file decides.
    Rates: ``command_rate`` in commands/s, ``telemetry_hz`` in Hz per stream.
    """

    keys: RobotKeys
    mode: str | None = "peer"
    listen: tuple[str, ...] | None = (DEFAULT_ENDPOINT,)
    connect: tuple[str, ...] | None = ()
    config_file: Path | None = None
    command_rate: float = 50.0
    command_burst: int = 20
    telemetry_hz: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_TELEMETRY_HZ))

    @classmethod
    def from_description(
        cls,
        zenoh_table: Mapping[str, object],
        robot_id: str,
        overrides: LinkOverrides | None = None,
        source: Path | None = None,
    ) -> LinkConfig:
        """Validate the description's ``[zenoh]`` table and apply the CLI ``overrides``.

        ``source`` is the description file: errors name it, and a relative ``config``
        path is taken from its directory. Raises :class:`LinkConfigError`.
        """
        where = f"{source}: [zenoh]" if source is not None else "[zenoh]"
        over = overrides or LinkOverrides()
        table = _Table(zenoh_table, where)
        table.reject_unknown(_TABLE_KEYS)

        config_file = over.config_file
        if config_file is None and "config" in zenoh_table:
            config_file = Path(table.string("config"))
            if not config_file.is_absolute() and source is not None:
                config_file = source.parent / config_file
        if config_file is not None and not config_file.is_file():
            raise LinkConfigError(f"{where} config: Zenoh config file {config_file} not found")

        mode = table.choice("mode", MODES) if "mode" in zenoh_table else None
        listen = over.listen or (table.endpoints("listen") if "listen" in zenoh_table else None)
        connect = over.connect or (table.endpoints("connect") if "connect" in zenoh_table else None)
        for endpoint in (*over.listen, *over.connect):
            check_endpoint(endpoint, "command line")
        if config_file is None:
            mode = mode or "peer"
            listen = listen if listen is not None else (DEFAULT_ENDPOINT,)
            connect = connect if connect is not None else ()

        try:
            keys = RobotKeys(over.robot_id or robot_id, table.string("prefix", DEFAULT_PREFIX))
        except ValueError as err:
            raise LinkConfigError(f"{where}: {err}") from err
        telemetry = _Table(table.table("telemetry"), f"{where} telemetry")
        telemetry.reject_unknown(STREAMS)
        config = cls(
            keys=keys,
            mode=mode,
            listen=listen,
            connect=connect,
            config_file=config_file,
            command_rate=table.number("command_rate", 50.0, low=0.1, high=10_000.0),
            command_burst=int(table.number("command_burst", 20, low=1, high=1000, integer=True)),
            telemetry_hz={
                s: telemetry.number(s, DEFAULT_TELEMETRY_HZ[s], low=0.0, high=1000.0)
                for s in STREAMS
            },
        )
        config.zenoh_config()  # surface what Zenoh itself refuses at load, not at open
        return config

    def zenoh_config(self) -> zenoh.Config:
        """A fresh :class:`zenoh.Config` for the robot's session."""
        conf = build_zenoh_config(self.config_file, self.mode, self.listen, self.connect)
        _insert(conf, "transport/link/tx/queue/congestion_control/drop/wait_before_drop",
                WAIT_BEFORE_DROP_US, "robot")
        return conf


@dataclass(frozen=True)
class OperatorConfig:
    """Zenoh settings of ``gaitd cmd|watch|list``: dial the robots, listen on nothing."""

    connect: tuple[str, ...] | None = (DEFAULT_ENDPOINT,)
    config_file: Path | None = None
    prefix: str = DEFAULT_PREFIX

    @classmethod
    def from_cli(
        cls, connect: Sequence[str], config_file: Path | None, prefix: str = DEFAULT_PREFIX
    ) -> OperatorConfig:
        """Validate the operator's ``--connect`` / ``--zenoh-config`` / ``--prefix``."""
        for endpoint in connect:
            check_endpoint(endpoint, "--connect")
        if config_file is not None and not config_file.is_file():
            raise LinkConfigError(f"--zenoh-config: Zenoh config file {config_file} not found")
        try:
            check_prefix(prefix)
        except ValueError as err:
            raise LinkConfigError(f"--prefix: {err}") from err
        default = None if config_file is not None else (DEFAULT_ENDPOINT,)
        config = cls(connect=tuple(connect) or default, config_file=config_file, prefix=prefix)
        config.zenoh_config()
        return config

    def zenoh_config(self) -> zenoh.Config:
        listen = () if self.config_file is None else None
        return build_zenoh_config(self.config_file, "peer", listen, self.connect)


def build_zenoh_config(
    config_file: Path | None,
    mode: str | None,
    listen: Sequence[str] | None,
    connect: Sequence[str] | None,
) -> zenoh.Config:
    """Config from ``config_file`` (or Zenoh's defaults) with the given settings on top.

    ``None`` leaves a setting to the file. Multicast scouting is always off; gossip
    scouting is off unless a config file says otherwise.
    """
    what = str(config_file) if config_file is not None else "gaitd defaults"
    try:
        conf = zenoh.Config.from_file(config_file) if config_file is not None else zenoh.Config()
    except zenoh.ZError as err:
        raise LinkConfigError(f"Zenoh config file {config_file}: {zenoh_message(err)}") from err
    if config_file is None:
        _insert(conf, "scouting/gossip/enabled", False, what)
    _insert(conf, "scouting/multicast/enabled", False, what)
    if mode is not None:
        _insert(conf, "mode", mode, what)
    if listen is not None:
        _insert(conf, "listen/endpoints", list(listen), what)
    if connect is not None:
        _insert(conf, "connect/endpoints", list(connect), what)
    return conf


def check_endpoint(endpoint: object, where: str) -> str:
    """Return ``endpoint`` if it looks like ``<protocol>/<address>``, else raise.

    IP transports need ``<host>:<port>`` with a port in 1 … 65535 (0 only for listening,
    where it means "any free port").
    """
    example = f"e.g. {DEFAULT_ENDPOINT} or tls/192.168.1.10:7447"
    if not isinstance(endpoint, str) or not _ENDPOINT.match(endpoint):
        raise LinkConfigError(
            f"{where}: endpoint {endpoint!r} must look like <protocol>/<address>, {example}"
        )
    protocol, address = endpoint.split("/", 1)
    if protocol in _IP_PROTOCOLS:
        port = _PORT.search(re.split(r"[?#]", address, maxsplit=1)[0])
        if port is None or not 0 <= int(port.group(1)) <= 65535:
            raise LinkConfigError(
                f"{where}: endpoint {endpoint!r} needs <host>:<port> with a port in "
                f"0 … 65535, {example}"
            )
    return endpoint


def _insert(conf: zenoh.Config, key: str, value: object, what: str) -> None:
    try:
        conf.insert_json5(key, json.dumps(value))
    except zenoh.ZError as err:
        problem = zenoh_message(err)
        raise LinkConfigError(f"{what}: Zenoh refuses {key} = {value!r}: {problem}") from err


class _Table:
    """Typed reads from one TOML table; every error names ``where`` and the key."""

    def __init__(self, table: Mapping[str, object], where: str) -> None:
        self._table = table
        self._where = where

    def _fail(self, key: str, problem: str) -> LinkConfigError:
        return LinkConfigError(f"{self._where} {key}: {problem}")

    def reject_unknown(self, allowed: Sequence[str]) -> None:
        for key in self._table:
            if key not in allowed:
                raise self._fail(key, f"unknown key; allowed keys: {', '.join(allowed)}")

    def string(self, key: str, default: str | None = None) -> str:
        value = self._table.get(key, default)
        if not isinstance(value, str) or not value:
            raise self._fail(key, f"must be a non-empty string, got {value!r}")
        return value

    def choice(self, key: str, allowed: Sequence[str]) -> str:
        value = self._table.get(key)
        if value not in allowed:
            raise self._fail(key, f"{value!r} is not allowed; allowed values: {', '.join(allowed)}")
        return str(value)

    def endpoints(self, key: str) -> tuple[str, ...]:
        value = self._table.get(key)
        if not isinstance(value, list):
            raise self._fail(key, f'must be a list of endpoints such as ["{DEFAULT_ENDPOINT}"]')
        return tuple(check_endpoint(e, f"{self._where} {key}") for e in value)

    def table(self, key: str) -> Mapping[str, object]:
        value = self._table.get(key, {})
        if not isinstance(value, Mapping):
            raise self._fail(key, "must be a table")
        return value

    def number(
        self, key: str, default: float, *, low: float, high: float, integer: bool = False
    ) -> float:
        value = self._table.get(key, default)
        kind = "an integer" if integer else "a number"
        if isinstance(value, bool) or not isinstance(value, int if integer else int | float):
            raise self._fail(key, f"must be {kind} in {low:g} … {high:g}, got {value!r}")
        if not (math.isfinite(value) and low <= value <= high):
            raise self._fail(key, f"{value!r} is outside the allowed {low:g} … {high:g}")
        return float(value)
