"""systemd/gaitd.service lints clean, scores "OK", and still permits what the loop needs.

``systemd-analyze verify`` insists that ExecStart's binary exists, so the unit is verified
as a copy whose ExecStart points at a stub in a temporary directory (docs/ref/runtime.md §3.2).
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
UNIT = ROOT / "systemd" / "gaitd.service"
RULES = ROOT / "systemd" / "99-gaitd.rules"
EXEC_START = "/usr/local/bin/gaitd run --config /etc/gaitd/robot.toml"

ANALYZE = shutil.which("systemd-analyze")
needs_analyze = pytest.mark.skipif(
    ANALYZE is None, reason="systemd-analyze is not installed (Debian: apt install systemd)"
)


def _analyze(*args: str) -> subprocess.CompletedProcess[str]:
    assert ANALYZE is not None
    return subprocess.run(
        [ANALYZE, *args], capture_output=True, text=True, timeout=60, check=False
    )


def _settings(text: str) -> list[tuple[str, str, str]]:
    """(section, key, value) for every assignment, in order; keys may repeat."""
    section, out = "", []
    for raw in text.splitlines():
        line = raw.strip()
        if not line or line.startswith(("#", ";")):
            continue
        if line.startswith("["):
            section = line.strip("[]")
            continue
        key, _, value = line.partition("=")
        out.append((section, key.strip(), value.strip()))
    return out


def _values(key: str) -> list[str]:
    return [v for _, k, v in _settings(UNIT.read_text()) if k == key]


def _one(key: str) -> str:
    values = _values(key)
    assert len(values) == 1, f"{key}= set {len(values)} times"
    return values[0]


@pytest.fixture
def stubbed_unit(tmp_path: Path) -> Path:
    stub = tmp_path / "gaitd-stub"
    stub.write_text("#!/bin/sh\nexit 0\n")
    stub.chmod(0o755)
    text = UNIT.read_text()
    assert f"ExecStart={EXEC_START}\n" in text
    unit = tmp_path / "gaitd.service"
    unit.write_text(text.replace("ExecStart=/usr/local/bin/gaitd ", f"ExecStart={stub} "))
    return unit


@needs_analyze
def test_the_unit_verifies_without_a_single_complaint(stubbed_unit: Path) -> None:
    result = _analyze("verify", str(stubbed_unit))
    assert result.returncode == 0, result.stderr
    assert result.stdout + result.stderr == ""


@needs_analyze
@pytest.mark.parametrize(
    ("line", "broken", "complaint"),
    [
        ("WatchdogSec=2s", "WatchdogSex=2s", "Unknown key 'WatchdogSex'"),
        ("Type=notify", "Type=notfy", "Failed to parse service type"),
        ("LimitRTPRIO=90", "LimitRTPRIO=ninety", "Failed to parse"),
    ],
)
def test_verify_would_catch_a_broken_unit(
    stubbed_unit: Path, line: str, broken: str, complaint: str
) -> None:
    text = stubbed_unit.read_text()
    assert f"\n{line}\n" in text
    stubbed_unit.write_text(text.replace(f"\n{line}\n", f"\n{broken}\n"))
    result = _analyze("verify", str(stubbed_unit))
    assert complaint in result.stderr


@needs_analyze
def test_the_security_exposure_is_ok_and_at_most_3(stubbed_unit: Path) -> None:
    result = _analyze("security", "--offline=yes", str(stubbed_unit))
    assert result.returncode == 0, result.stderr
    match = re.search(r"Overall exposure level for gaitd\.service: (\d+\.\d+) (\w+)", result.stdout)
    assert match is not None, result.stdout
    assert float(match[1]) <= 3.0
    assert match[2] == "OK"
    # systemd's own view of what stays permitted: real time, devices, the network
    lines = {
        ln.split()[1]: ln.split()[0]
        for ln in result.stdout.splitlines()
        if ln.startswith(("✓", "✗"))
    }
    assert lines["RestrictRealtime="] == "✗"  # may acquire real-time scheduling
    assert lines["PrivateDevices="] == "✗"  # may reach device nodes (the allowed ttys)
    assert lines["CapabilityBoundingSet=~CAP_IPC_LOCK"] == "✓"  # mlock via the limit only
    assert lines["CapabilityBoundingSet=~CAP_SYS_(NICE|RESOURCE)"] == "✓"


def test_the_service_shape_the_issue_asks_for() -> None:
    assert _one("ExecStart") == EXEC_START
    assert _one("Type") == "notify"
    assert _one("NotifyAccess") == "main"
    assert _one("Restart") == "on-failure"
    watchdog = _one("WatchdogSec")
    assert re.fullmatch(r"[1-9]\d*s", watchdog)
    assert _one("User") == "gaitd"
    assert "dialout" in _one("SupplementaryGroups").split()
    stop_s = int(_one("TimeoutStopSec").removesuffix("s"))
    assert stop_s >= 10  # the walk-down on SIGTERM: stop, stand, rest, unload
    assert _one("KillMode") == "mixed"  # the recorder child records that walk-down


def test_the_unit_still_permits_fifo_mlock_serial_and_can() -> None:
    assert int(_one("LimitRTPRIO")) >= 80  # the shipped descriptions ask for priority 80
    assert _one("LimitMEMLOCK") == "infinity"
    assert _one("RestrictRealtime") == "no"
    assert not _values("CPUSchedulingPolicy")  # only the control thread goes FIFO
    assert _values("PrivateDevices") in ([], ["no"])
    assert _values("PrivateNetwork") in ([], ["no"])
    assert _one("DevicePolicy") == "closed"
    allowed = set(_values("DeviceAllow"))
    assert {"char-ttyUSB rw", "char-ttyACM rw"} <= allowed
    families = _one("RestrictAddressFamilies").split()
    assert not families[0].startswith("~")
    assert {"AF_CAN", "AF_UNIX", "AF_INET"} <= set(families)  # CAN, sd_notify, Zenoh


def _expand(names: list[str], seen: set[str] | None = None) -> set[str]:
    """System calls named by a SystemCallFilter= list, groups expanded by systemd itself."""
    seen = set() if seen is None else seen
    calls = {n for n in names if not n.startswith("@")}
    groups = [n for n in names if n.startswith("@") and n not in seen]
    if not groups:
        return calls
    seen.update(groups)
    result = _analyze("syscall-filter", *groups)
    assert result.returncode == 0, result.stderr
    members = [
        line.strip()
        for line in result.stdout.splitlines()
        if line.startswith("    ") and not line.strip().startswith("#")
    ]
    return calls | _expand(members, seen)


@needs_analyze
def test_the_system_call_filter_keeps_the_loops_calls() -> None:
    allow: set[str] = set()
    deny: set[str] = set()
    for value in _values("SystemCallFilter"):
        if value.startswith("~"):
            deny |= _expand(value[1:].split())
        else:
            allow |= _expand(value.split())
    permitted = allow - deny
    needed = {
        "sched_setscheduler",  # SCHED_FIFO for the control thread
        "mlockall",  # memory locking
        "prctl",  # timer slack
        "clock_nanosleep",  # the deadline sleep
        "socket", "bind", "sendto", "recvfrom", "ioctl", "setsockopt",  # AF_CAN, AF_UNIX
    }
    assert needed <= permitted, sorted(needed - permitted)
    assert "setuid" not in permitted and "mount" not in permitted  # the filter does filter


_RULE_TOKEN = re.compile(
    r'\s*(?P<key>[A-Z_]+)(?:\{(?P<attr>[A-Za-z0-9_]+)\})?\s*(?P<op>==|!=|\+=|-=|:=|=)\s*"(?P<value>[^"]*)"\s*'
)
_MATCH_KEYS = {"SUBSYSTEM", "ACTION", "KERNELS", "ENV", "ATTRS"}
_ASSIGN_KEYS = {"SYMLINK", "GROUP", "MODE", "NAME", "ATTR"}


def _rules() -> list[list[re.Match[str]]]:
    rules = []
    for number, raw in enumerate(RULES.read_text().splitlines(), 1):
        line = raw.lstrip("# ") if raw.startswith("# SUBSYSTEM") else raw
        if not line.strip() or line.startswith("#"):
            continue
        tokens = []
        for part in line.split(", "):
            match = _RULE_TOKEN.fullmatch(part)
            assert match is not None, f"99-gaitd.rules:{number}: cannot parse {part!r}"
            tokens.append(match)
        rules.append(tokens)
    return rules


def test_the_udev_rules_are_well_formed() -> None:
    rules = _rules()
    assert len(rules) >= 8
    for tokens in rules:
        for t in tokens:
            if t["op"] in ("==", "!="):
                assert t["key"] in _MATCH_KEYS, t[0]
            else:
                assert t["key"] in _ASSIGN_KEYS, t[0]
        keys = {t["key"]: t["value"] for t in tokens}
        assert keys["SUBSYSTEM"] in ("tty", "net")
        if keys["SUBSYSTEM"] == "tty":
            assert keys["SYMLINK"].startswith("gaitd-")
            assert (keys["GROUP"], keys["MODE"]) == ("dialout", "0660")
        else:
            assert re.fullmatch(r"gaitd-can\d", keys["NAME"])  # ≤ 15 bytes, no kernel name


def test_the_udev_rules_create_every_serial_port_the_shipped_descriptions_use() -> None:
    links = {
        "/dev/" + t["value"] for tokens in _rules() for t in tokens if t["key"] == "SYMLINK"
    }
    for robot in ("hexapod", "quadruped"):
        path = ROOT / "firmware_host" / "robots" / f"{robot}.toml"
        description = tomllib.loads(path.read_text())
        ports = {b["port"] for b in description.get("buses", {}).values() if "port" in b}
        ports.add(description["imu"]["port"])
        assert ports <= links, (robot, sorted(ports - links))
