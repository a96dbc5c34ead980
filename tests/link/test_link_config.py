"""The ``[zenoh]`` table, CLI overrides and Zenoh config files (issue 6, "Robot side")."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import pytest

from firmware_host.link import LinkConfig, LinkConfigError, LinkOverrides, OperatorConfig
from firmware_host.link.cliargs import add_robot_link_arguments, robot_link_overrides

SHIPPED = Path(__file__).resolve().parents[2] / "systemd" / "zenoh"


def effective(config: LinkConfig | OperatorConfig, key: str) -> Any:
    return json.loads(config.zenoh_config().get_json(key))


def test_defaults_listen_on_loopback_only_with_no_scouting() -> None:
    config = LinkConfig.from_description({}, "hexapod")
    assert config.keys.base == "gaitd/hexapod"
    assert (config.mode, config.listen, config.connect) == ("peer", ("tcp/127.0.0.1:7447",), ())
    assert config.telemetry_hz == {"joints": 25.0, "imu": 25.0, "cpg": 25.0, "loop": 5.0,
                                  "health": 1.0, "pose": 25.0}
    assert effective(config, "mode") == "peer"
    assert effective(config, "listen/endpoints") == ["tcp/127.0.0.1:7447"]
    assert effective(config, "scouting/multicast/enabled") is False
    assert effective(config, "scouting/gossip/enabled") is False
    wait = "transport/link/tx/queue/congestion_control/drop/wait_before_drop"
    assert effective(config, wait) == 100


def test_table_values_and_cli_overrides() -> None:
    table = {"mode": "client", "listen": ["tcp/127.0.0.1:7500"], "connect": ["tcp/10.0.0.2:7447"],
             "prefix": "lab/gaitd", "command_rate": 5, "command_burst": 2,
             "telemetry": {"joints": 0, "loop": 1.5}}
    config = LinkConfig.from_description(table, "hexapod")
    assert config.keys.alive == "lab/gaitd/hexapod/alive"
    assert config.mode == "client" and config.connect == ("tcp/10.0.0.2:7447",)
    assert (config.command_rate, config.command_burst) == (5.0, 2)
    assert config.telemetry_hz == {"joints": 0.0, "imu": 25.0, "cpg": 25.0, "loop": 1.5,
                                   "health": 1.0, "pose": 25.0}

    parser = argparse.ArgumentParser()
    add_robot_link_arguments(parser)
    args = parser.parse_args(["--listen", "tcp/127.0.0.1:7600", "--listen", "tcp/127.0.0.1:7601",
                              "--id", "hexapod2"])
    overridden = LinkConfig.from_description(table, "hexapod", robot_link_overrides(args))
    assert overridden.listen == ("tcp/127.0.0.1:7600", "tcp/127.0.0.1:7601")
    assert overridden.keys.robot_id == "hexapod2"
    assert overridden.connect == ("tcp/10.0.0.2:7447",)


def test_a_config_file_decides_unless_endpoints_are_given(tmp_path: Path) -> None:
    file = tmp_path / "zenoh.json5"
    file.write_text('{ mode: "peer", listen: { endpoints: ["tcp/127.0.0.1:7700"] },\n'
                    "  scouting: { multicast: { enabled: true }, gossip: { enabled: true } } }")
    description = tmp_path / "robot.toml"
    config = LinkConfig.from_description({"config": "zenoh.json5"}, "hexapod", source=description)
    assert config.config_file == file and config.listen is None and config.mode is None
    assert effective(config, "listen/endpoints") == ["tcp/127.0.0.1:7700"]
    assert effective(config, "scouting/multicast/enabled") is False  # always off
    assert effective(config, "scouting/gossip/enabled") is True  # the file's choice
    cli = LinkConfig.from_description({}, "hexapod", LinkOverrides(
        config_file=file, listen=("tcp/127.0.0.1:7701",)))
    assert effective(cli, "listen/endpoints") == ["tcp/127.0.0.1:7701"]


@pytest.mark.parametrize("name", ["robot-secure.json5", "operator-secure.json5",
                                  "observer-secure.json5"])
def test_shipped_secure_configs_parse_and_deny_by_default(name: str) -> None:
    config = OperatorConfig.from_cli([], SHIPPED / name)
    assert effective(config, "transport/link/tls/enable_mtls") is True
    assert effective(config, "scouting/multicast/enabled") is False
    if name.startswith("robot"):
        acl = effective(config, "access_control")
        assert acl["enabled"] is True and acl["default_permission"] == "deny"
        policies = {p["subjects"][0]: set(p["rules"]) for p in acl["policies"]}
        assert "cmd-in" in policies["operators"] and "cmd-in" not in policies["observers"]


BAD_TABLES = [
    pytest.param({"moode": "peer"}, "[zenoh] moode: unknown key; allowed keys: mode", id="key"),
    pytest.param({"mode": "router"}, "'router' is not allowed; allowed values: peer, client",
                 id="mode"),
    pytest.param({"listen": "tcp/127.0.0.1:7447"}, "listen: must be a list of endpoints",
                 id="listen-not-list"),
    pytest.param({"listen": ["127.0.0.1:7447"]}, "must look like <protocol>/<address>",
                 id="endpoint"),
    pytest.param({"connect": ["tcp127.0.0.1"]}, "must look like <protocol>/<address>",
                 id="connect"),
    pytest.param({"listen": ["tcp/127.0.0.1"]}, "needs <host>:<port>", id="no-port"),
    pytest.param({"connect": ["tls/robot.local:99999"]}, "port in 0 … 65535", id="port"),
    pytest.param({"prefix": "gaitd/*"}, "not a valid key segment", id="prefix"),
    pytest.param({"command_rate": -1}, "command_rate: -1 is outside the allowed 0.1 … 10000",
                 id="rate"),
    pytest.param({"command_rate": True}, "command_rate: must be a number", id="rate-bool"),
    pytest.param({"command_burst": 2.5}, "command_burst: must be an integer", id="burst"),
    pytest.param({"telemetry": {"joint": 5}}, "telemetry joint: unknown key; allowed keys: "
                 "joints, imu, cpg, loop", id="stream"),
    pytest.param({"telemetry": {"imu": "fast"}}, "telemetry imu: must be a number", id="hz"),
    pytest.param({"telemetry": {"imu": float("nan")}}, "outside the allowed", id="hz-nan"),
    pytest.param({"telemetry": 5}, "telemetry: must be a table", id="not-table"),
    pytest.param({"config": "missing.json5"}, "Zenoh config file", id="missing-file"),
]


@pytest.mark.parametrize(("table", "message"), BAD_TABLES)
def test_bad_tables_name_the_file_and_key(table: dict[str, Any], message: str) -> None:
    source = Path("/robots/hexapod.toml")
    with pytest.raises(LinkConfigError) as err:
        LinkConfig.from_description(table, "hexapod", source=source)
    assert str(err.value).startswith("/robots/hexapod.toml: [zenoh]")
    assert message in str(err.value)
    assert " at /" not in str(err.value)  # no Rust source locations


def test_bad_robot_ids_and_broken_config_files(tmp_path: Path) -> None:
    with pytest.raises(LinkConfigError, match="robot id 'hexa/pod' is not a valid key segment"):
        LinkConfig.from_description({}, "hexa/pod")
    with pytest.raises(LinkConfigError, match="robot id"):
        LinkConfig.from_description({}, "hexapod", LinkOverrides(robot_id="*"))
    broken = tmp_path / "broken.json5"
    broken.write_text("{ mode: ")
    with pytest.raises(LinkConfigError, match=f"Zenoh config file {broken}"):
        LinkConfig.from_description({}, "hexapod", LinkOverrides(config_file=broken))
    typo = tmp_path / "typo.json5"
    typo.write_text('{ mood: "peer" }')
    with pytest.raises(LinkConfigError, match="unknown field `mood`"):
        LinkConfig.from_description({}, "hexapod", LinkOverrides(config_file=typo))


def test_operator_config_dials_loopback_by_default_and_listens_on_nothing(
    tmp_path: Path,
) -> None:
    config = OperatorConfig.from_cli([], None)
    assert config.connect == ("tcp/127.0.0.1:7447",)
    assert effective(config, "listen/endpoints") == []
    assert effective(config, "connect/endpoints") == ["tcp/127.0.0.1:7447"]
    with pytest.raises(LinkConfigError, match="--connect: endpoint 'localhost:7447'"):
        OperatorConfig.from_cli(["localhost:7447"], None)
    with pytest.raises(LinkConfigError, match=r"--zenoh-config: .* not found"):
        OperatorConfig.from_cli([], tmp_path / "nope.json5")
    with pytest.raises(LinkConfigError, match="--prefix"):
        OperatorConfig.from_cli([], None, prefix="a//b")
