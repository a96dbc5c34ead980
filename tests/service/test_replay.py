"""A recorded sim run reads back, replays bit for bit, and a doctored input is caught."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import jsonschema
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from simrun import tolerant_copy

from firmware_host.cli import main
from firmware_host.verbs.replay import not_replayed
from firmware_host.verbs.tune import with_feedback


def _record(robot: str, path: Path) -> None:
    config = tolerant_copy(robot, path.parent)
    if robot == "hexapod":
        # The shipped hexapod gains leave pitch and roll off, so a nudged pitch would not
        # matter; give the tripod some so that it does (k_y as shipped).
        config.write_text(with_feedback(config.read_text(), "tripod", 0.3, 0.3, 4.0))
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "firmware_host.cli",
            "sim",
            "--config",
            str(config),
            "--duration",
            "3.5",
            "--no-network",
            "--record",
            str(path),
        ],
        capture_output=True,
        text=True,
        timeout=180,
        check=False,
    )
    assert result.returncode == 0, result.stderr


def _alter_attitude(source: Path, target: Path) -> int:
    """Copy ``source`` with the pitch of one walking tick's attitude nudged; its tick."""
    with source.open("rb") as f_in, target.open("wb") as f_out:
        reader = make_reader(f_in)
        writer = Writer(f_out)
        writer.start()
        for meta in reader.iter_metadata():
            writer.add_metadata(meta.name, dict(meta.metadata))
        for att in reader.iter_attachments():
            writer.add_attachment(att.create_time, att.log_time, att.name, att.media_type, att.data)
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        altered = -1
        walking_ticks = 0
        for schema, channel, message in reader.iter_messages():
            if schema is not None and schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(
                    schema.name, schema.encoding, schema.data
                )
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    channel.topic,
                    channel.message_encoding,
                    schemas[schema.id] if schema is not None else 0,
                    dict(channel.metadata),
                )
            data = message.data
            if channel.topic == "/tick":
                body = json.loads(data)
                if body["mode"] == "walk" and body["attitude"].get("pitch") is not None:
                    walking_ticks += 1
                    if walking_ticks == 50:
                        body["attitude"]["pitch"] += 0.01
                        altered = body["tick"]
                        data = json.dumps(body).encode()
            writer.add_message(
                channels[channel.id], message.log_time, data, message.publish_time, message.sequence
            )
        writer.finish()
    assert altered >= 0, "no walking tick with an attitude"
    return altered


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["hexapod", "quadruped"])
def test_recorded_sim_run_is_valid_replays_exactly_and_catches_a_change(
    robot: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / f"{robot}.mcap"
    _record(robot, path)
    with path.open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None
        names = {s.name for s in summary.schemas.values()}
        assert {"gaitd.Tick", "foxglove.Log", "foxglove.FrameTransform"} <= names
        checked = 0
        validators: dict[int, Any] = {}  # one checked validator per schema, not one a message
        for schema, channel, message in reader.iter_messages():
            assert schema is not None
            if schema.id not in validators:
                body = json.loads(schema.data)
                validator_class = jsonschema.validators.validator_for(body)
                validator_class.check_schema(body)
                validators[schema.id] = validator_class(body)
            validators[schema.id].validate(json.loads(message.data))
            checked += channel.topic == "/tick"
        assert checked > 200

    assert main(["replay", str(path), "--verify"]) == 0
    said = capsys.readouterr().out
    found = re.fullmatch(
        rf"{re.escape(str(path))}: (\d+) controller ticks of (\d+) replayed, all identical; "
        r"(\d+) ticks in ([a-z/]+) are not controller ticks \(the controller runs while "
        r"standing, walking and stopping; the others ramp a pose or hold one\)\n", said)
    assert found, said
    replayed, total, other = (int(found.group(i)) for i in (1, 2, 3))
    assert replayed + other == total and replayed > 0 and other > 0
    assert {"init", "standup", "rest"} <= set(found.group(4).split("/"))

    doctored = tmp_path / "doctored.mcap"
    tick = _alter_attitude(path, doctored)
    assert main(["replay", str(doctored), "--verify"]) == 1
    assert f"tick {tick}: " in capsys.readouterr().err


def test_replay_of_a_missing_file_is_a_clear_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["replay", str(tmp_path / "none.mcap"), "--verify"]) == 2
    assert "none.mcap" in capsys.readouterr().err


def test_verify_says_which_ticks_it_did_not_replay_and_why() -> None:
    assert not_replayed({}) == ""
    assert not_replayed({"init": 3, "standup": 100, "rest": 100}) == (
        "; 203 ticks in init/standup/rest are not controller ticks (the controller runs "
        "while standing, walking and stopping; the others ramp a pose or hold one)")
