"""The README's LAN section as written: its openssl block makes the CA, certificates and
users.txt, and ``gaitd cmd`` / ``gaitd watch`` reach a robot over mutual TLS with the
shipped configs, and reach nothing without the operator's certificate (issue 14).

Only the robot's address in the block's first line is changed, to 127.0.0.1; the shipped
``systemd/zenoh/*-secure.json5`` get the certificate folder and the operator's password
from users.txt, as the README tells a person to do.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path

import pytest
from linkrig import TestRobot, endpoint
from loopback import free_port

from firmware_host.cli import main

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "systemd" / "zenoh"
MARKER = "<!-- lan-certificates:"
ADDRESS_LINE = "ROBOT_ADDRESS=192.168.1.10\n"

pytestmark = pytest.mark.skipif(shutil.which("openssl") is None, reason="needs the openssl CLI")


def readme_block() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    found = re.search(re.escape(MARKER) + r".*?-->\n```sh\n(.*?)```", text, re.S)
    assert found, "README.md has no lan-certificates block"
    return found.group(1)


@pytest.fixture(scope="module")
def pki(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("fleet")
    block = readme_block()
    assert block.startswith(ADDRESS_LINE)
    script = "set -eu\nROBOT_ADDRESS=127.0.0.1\n" + block.removeprefix(ADDRESS_LINE)
    made = subprocess.run(["bash", "-c", script], cwd=folder, capture_output=True, text=True,
                          timeout=60, check=False)
    assert made.returncode == 0, made.stderr
    return folder


def configured(name: str, pki: Path, out: Path, drop: tuple[str, ...] = ()) -> Path:
    """The shipped ``name`` with the certificates in ``pki`` and the operator's password
    from users.txt; lines holding any of ``drop`` removed."""
    password = dict(line.split(":", 1) for line in (pki / "users.txt").read_text().split())
    text = (SHIPPED / name).read_text().replace("/etc/gaitd/tls/", f"{pki}/")
    text = text.replace('"change-me-operator"', f'"{password["operator"]}"')
    text = "".join(line for line in text.splitlines(keepends=True)
                   if not any(d in line for d in drop))
    path = out / name
    path.write_text(text)
    return path


def test_the_block_makes_a_ca_three_certificates_and_users(pki: Path) -> None:
    for name in ("ca", "robot", "operator", "observer"):
        assert (pki / f"{name}.pem").is_file()
        assert (pki / f"{name}.key").stat().st_mode & 0o077 == 0  # chmod 600
    users = (pki / "users.txt").read_text().split()
    assert [u.split(":")[0] for u in users] == ["operator", "observer"]
    assert all(len(u.split(":")[1]) == 32 for u in users)
    shown = subprocess.run(
        ["openssl", "x509", "-in", str(pki / "robot.pem"), "-noout", "-text"],
        capture_output=True, text=True, check=True, timeout=30).stdout
    assert "IP Address:127.0.0.1" in shown and re.search(r"Subject: CN ?= ?robot\n", shown)


@pytest.fixture
def lan_robot(pki: Path, tmp_path: Path, robots: Callable[..., TestRobot]) -> TestRobot:
    port = free_port()
    config = configured("robot-secure.json5", pki, tmp_path)
    return robots("hexapod", port=port, zenoh_config=config, listen=endpoint(port, "tls"))


def test_cmd_and_watch_reach_the_robot_with_the_shipped_operator_config(
    lan_robot: TestRobot, pki: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = str(configured("operator-secure.json5", pki, tmp_path))
    link = ["--zenoh-config", config, "--connect", lan_robot.endpoint, "--timeout", "5"]
    assert main(["cmd", "gait", "wave", *link]) == 0
    assert capsys.readouterr().out.startswith("hexapod: ok at tick ")
    assert lan_robot.snapshot()["state"]["gait"] == "wave"
    assert main(["watch", "--once", *link]) == 0
    assert "hexapod  ALIVE" in capsys.readouterr().out


def test_without_the_operator_certificate_cmd_reaches_nothing(
    lan_robot: TestRobot, pki: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = configured("operator-secure.json5", pki, tmp_path,
                        drop=("connect_private_key", "connect_certificate"))
    assert "operator.pem" not in config.read_text()
    link = ["--zenoh-config", str(config), "--connect", lan_robot.endpoint, "--timeout", "2"]
    assert main(["cmd", "gait", "wave", *link]) == 3
    assert "no robot reachable" in capsys.readouterr().err
    assert lan_robot.snapshot()["applied"] == []
