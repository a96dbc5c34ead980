"""The shipped secure configs on loopback: mTLS + user/password + deny-by-default ACL.

A throw-away CA and certificates are made with the ``openssl`` CLI. The shipped
``systemd/zenoh/*-secure.json5`` files are used as they are, with only their certificate
directory pointed at the temporary one (issue 6, "Security and fleets").
"""

from __future__ import annotations

import shutil
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from linkrig import TestRobot, endpoint
from loopback import free_port

from firmware_host.link import (
    CommandTimeoutError,
    LinkOpenError,
    OperatorConfig,
    OperatorLink,
    RobotView,
)

SHIPPED = Path(__file__).resolve().parents[2] / "systemd" / "zenoh"
CERT_DIR = "/etc/gaitd/tls/"

pytestmark = pytest.mark.skipif(shutil.which("openssl") is None, reason="needs the openssl CLI")


def openssl(*argv: str, cwd: Path) -> None:
    subprocess.run(["openssl", *argv], cwd=cwd, check=True, capture_output=True, timeout=30)


def make_ca(directory: Path, name: str) -> None:
    directory.mkdir()
    openssl("req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1",
            "-nodes", "-keyout", "ca.key", "-out", "ca.pem", "-days", "1", "-subj", f"/CN={name}",
            cwd=directory)


def make_cert(directory: Path, name: str) -> None:
    (directory / f"{name}.ext").write_text(
        "subjectAltName=IP:127.0.0.1,DNS:localhost\nbasicConstraints=CA:FALSE\n"
        "extendedKeyUsage=serverAuth,clientAuth\n")
    openssl("req", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes",
            "-keyout", f"{name}.key", "-out", f"{name}.csr", "-subj", f"/CN={name}", cwd=directory)
    openssl("x509", "-req", "-in", f"{name}.csr", "-CA", "ca.pem", "-CAkey", "ca.key",
            "-CAcreateserial", "-out", f"{name}.pem", "-days", "1", "-extfile", f"{name}.ext",
            cwd=directory)


@pytest.fixture(scope="module")
def pki(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``fleet/`` (CA, robot, operator, observer, users.txt) and ``rogue/`` (another CA)."""
    root = tmp_path_factory.mktemp("pki")
    make_ca(root / "fleet", "gaitd-test-fleet-ca")
    for name in ("robot", "operator", "observer"):
        make_cert(root / "fleet", name)
    (root / "fleet" / "users.txt").write_text(
        "operator:change-me-operator\nobserver:change-me-observer\n")
    make_ca(root / "rogue", "rogue-ca")
    make_cert(root / "rogue", "operator")  # right name, wrong CA
    return root


def shipped(name: str, pki_dir: Path, out: Path, **replace: str) -> Path:
    """The shipped ``name`` with its certificate directory moved to ``pki_dir``."""
    text = (SHIPPED / name).read_text().replace(CERT_DIR, f"{pki_dir}/")
    for old, new in replace.items():
        text = text.replace(old, new)
    path = out / f"{pki_dir.name}-{name}"
    path.write_text(text)
    return path


@pytest.fixture
def secure_robot(pki: Path, tmp_path: Path, robots: Callable[..., TestRobot]) -> TestRobot:
    config = shipped("robot-secure.json5", pki / "fleet", tmp_path)
    port = free_port()
    return robots("hexapod", port=port, zenoh_config=config, listen=endpoint(port, "tls"))


def open_as(robot: TestRobot, config: Path, require_peer: bool = True) -> OperatorLink:
    return OperatorLink.open(OperatorConfig.from_cli([robot.endpoint], config), require_peer)


def watch(op: OperatorLink, seconds: float) -> RobotView:
    feed = op.feed("hexapod", ("imu",))
    try:
        deadline = time.monotonic() + seconds
        view = feed.poll()
        while time.monotonic() < deadline and not (view.status and "imu" in view.telemetry):
            time.sleep(0.05)
            view = feed.poll()
        return view
    finally:
        feed.close()


def test_plain_tcp_to_the_tls_port_gets_nothing(secure_robot: TestRobot) -> None:
    assert secure_robot.endpoint.startswith("tls/127.0.0.1:")
    plain = "tcp/" + secure_robot.endpoint.removeprefix("tls/")
    with pytest.raises(LinkOpenError, match="no robot reachable"):
        OperatorLink.open(OperatorConfig.from_cli([plain], None))


def test_operator_commands_and_reads(secure_robot: TestRobot, pki: Path, tmp_path: Path) -> None:
    config = shipped("operator-secure.json5", pki / "fleet", tmp_path)
    with open_as(secure_robot, config) as op:
        assert op.alive(timeout=2) == ["hexapod"]
        reply = op.command("hexapod", "gait", {"gait": "wave"}, timeout=3)
        assert reply.ok and reply.body["state"]["gait"] == "wave"
        view = watch(op, 3)
        assert view.alive and view.status is not None and "imu" in view.telemetry


def test_observer_reads_but_cannot_command(
    secure_robot: TestRobot, pki: Path, tmp_path: Path
) -> None:
    config = shipped("observer-secure.json5", pki / "fleet", tmp_path)
    before = secure_robot.snapshot()
    with open_as(secure_robot, config) as op:
        assert op.alive(timeout=2) == ["hexapod"]
        view = watch(op, 3)
        assert view.alive and view.status is not None and "imu" in view.telemetry
        with pytest.raises(CommandTimeoutError, match="access control"):
            op.command("hexapod", "walk", {}, timeout=1)
    assert secure_robot.snapshot() == before
    counters = secure_robot.link.counters
    assert counters.commands == counters.refused == 0  # the query never reached the robot


@pytest.mark.parametrize("case", ["rogue-certificate", "wrong-password"])
def test_peer_without_valid_credentials_gets_nothing(
    secure_robot: TestRobot, pki: Path, tmp_path: Path, case: str
) -> None:
    if case == "rogue-certificate":
        config = shipped("operator-secure.json5", pki / "rogue", tmp_path)
    else:
        config = shipped("operator-secure.json5", pki / "fleet", tmp_path,
                         **{"change-me-operator": "guess"})
    with pytest.raises(LinkOpenError, match="no robot reachable"):
        open_as(secure_robot, config)
    with open_as(secure_robot, config, require_peer=False) as op:
        assert op.alive(timeout=0.5) == []
        view = watch(op, 1.0)
        assert view.samples == 0 and not view.alive
        with pytest.raises(CommandTimeoutError):
            op.command("hexapod", "walk", {}, timeout=0.5)
    assert secure_robot.link.counters.commands == 0
