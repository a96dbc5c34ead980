"""The ``gaitd servo`` tools, run through the real CLI entry point against the simulator."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from firmware_host.cli import main
from sim_stub.lx224_bus import SimServoBus

MakeSim = Callable[..., SimServoBus]


# Per-reply timeout of the tools in these tests: generous, because this machine is shared.
TIMEOUT = "0.25"


def gaitd(capsys: pytest.CaptureFixture[str], tool: str, *argv: str) -> tuple[int, str, str]:
    code = main(["servo", tool, "--timeout", TIMEOUT, *argv])
    out, err = capsys.readouterr()
    return code, out, err


def as_json(out: str) -> Any:
    """The ``result`` of a tool's --json answer, after checking the shape every tool uses."""
    answer = json.loads(out)
    assert set(answer) == {"ok", "tool", "port", "result"}, answer
    assert isinstance(answer["ok"], bool) and isinstance(answer["tool"], str)
    return answer["result"]


def test_scan_lists_the_servos_that_answer(make_sim: MakeSim, capsys: Any) -> None:
    sim = make_sim([1, 2, 5], positions=[400, 500, 612])
    code, out, _ = gaitd(capsys, "scan", "--port", sim.port, "--ids", "1-6", "--json")
    assert code == 0
    result = as_json(out)
    assert [s["servo_id"] for s in result["servos"]] == [1, 2, 5]
    assert result["servos"][2]["position"] == 612 and result["duplicates"] == []
    code, out, _ = gaitd(capsys, "scan", "--port", sim.port, "--ids", "2,5")
    assert code == 0 and "612" in out and "11.10 V" in out
    assert sim.frames_heard == (6 + 3 * 2) + (2 + 2 * 2), "reads only: 1 per ID, 2 more if found"
    assert not any(s.loaded for s in sim.servos)


def test_scan_shows_its_progress_over_the_ids_on_stderr(make_sim: MakeSim, capsys: Any) -> None:
    sim = make_sim([3, 18])
    code, out, err = gaitd(capsys, "scan", "--port", sim.port, "--ids", "1-20", "--json")
    assert code == 0 and [s["servo_id"] for s in as_json(out)["servos"]] == [3, 18]
    assert err.splitlines() == [  # a line every PROGRESS_EVERY (16) IDs and at the end
        f"scanning {sim.port}: ID 16 (16/20), 1 answered",
        f"scanning {sim.port}: ID 20 (20/20), 2 answered",
    ]


@pytest.mark.parametrize(("argv", "code", "error"), [
    (["read", "--id", "9"], 1, "servo 9"),
    (["move", "--id", "3", "--degrees", "150"], 2, "150.0° is outside the servo's -120..120°; "
                                                   "nothing written"),
])
def test_a_failure_with_json_has_the_same_shape(
        make_sim: MakeSim, capsys: Any, argv: list[str], code: int, error: str) -> None:
    sim = make_sim([3])
    got, out, err = gaitd(capsys, argv[0], "--port", sim.port, *argv[1:], "--json")
    answer = json.loads(out)
    assert got == code and err == ""
    assert (answer["ok"], answer["tool"], answer["port"]) == (False, argv[0], sim.port)
    assert set(answer) == {"ok", "tool", "port", "error"} and error in answer["error"]


def test_scan_of_an_empty_bus_says_so(make_sim: MakeSim, capsys: Any) -> None:
    sim = make_sim([40])
    code, out, _ = gaitd(capsys, "scan", "--port", sim.port, "--ids", "1-2")
    assert code == 1
    assert "no servo answered" in out and "1-2" in out


def test_scan_reports_a_duplicate_id(make_sim: MakeSim, capsys: Any) -> None:
    sim = make_sim([1, 4, 4])
    code, out, _ = gaitd(capsys, "scan", "--port", sim.port, "--ids", "1,4", "--json")
    assert code == 1
    result = as_json(out)
    assert result["duplicates"] == [4]
    assert [s["servo_id"] for s in result["servos"]] == [1]


def test_read_one_and_all(make_sim: MakeSim, capsys: Any) -> None:
    sim = make_sim([2, 3], positions=[450, 550])
    sim.servo(3).temperature_c = 41
    code, out, _ = gaitd(capsys, "read", "--port", sim.port, "--id", "3", "--json")
    assert code == 0
    (info,) = as_json(out)["servos"]
    assert info["position"] == 550 and info["temperature_c"] == 41
    assert (info["angle_min"], info["angle_max"], info["vin_max_mv"]) == (0, 1000, 14000)
    assert info["loaded"] is False and info["offset"] == 0
    code, out, _ = gaitd(capsys, "read", "--port", sim.port, "--all", "--ids", "2-4")
    assert code == 0 and "servo 2" in out and "servo 3" in out and "-12.0°" in out


def test_set_id_renumbers_the_only_servo_and_reads_it_back(make_sim: MakeSim, capsys: Any) -> None:
    sim = make_sim([1])
    code, out, _ = gaitd(capsys, "set-id", "--port", sim.port, "--new-id", "7")
    assert code == 0 and "is now ID 7" in out
    assert sim.servos[0].servo_id == 7


def test_set_id_refuses_to_guess_or_to_duplicate(make_sim: MakeSim, capsys: Any) -> None:
    sim = make_sim([1, 2])
    code, _, err = gaitd(capsys, "set-id", "--port", sim.port, "--new-id", "9")
    assert code == 1 and "several servos answered" in err
    code, _, err = gaitd(capsys, "set-id", "--port", sim.port, "--id", "1", "--new-id", "2")
    assert code == 1 and "already used" in err and "nothing written" in err
    code, _, err = gaitd(capsys, "set-id", "--port", sim.port, "--id", "5", "--new-id", "6")
    assert code == 1 and "no answer from servo 5" in err
    assert [s.servo_id for s in sim.servos] == [1, 2]


def test_move_load_unload(make_sim: MakeSim, capsys: Any) -> None:
    sim = make_sim([3])
    code, _, _ = gaitd(
        capsys, "move", "--port", sim.port, "--id", "3", "--degrees", "24", "--time", "0"
    )
    assert code == 0
    deadline = time.monotonic() + 1.0  # a move is not acknowledged: wait for the servo
    while not sim.servo(3).loaded and time.monotonic() < deadline:
        time.sleep(0.005)
    assert sim.servo(3).loaded
    code, _, _ = gaitd(capsys, "unload", "--port", sim.port, "--id", "3")
    assert code == 0 and not sim.servo(3).loaded
    assert sim.servo(3).position_units == pytest.approx(600, abs=100)  # on its way or there
    code, _, _ = gaitd(capsys, "load", "--port", sim.port, "--id", "3", "--json")
    assert code == 0 and sim.servo(3).loaded
    code, _, err = gaitd(capsys, "move", "--port", sim.port, "--id", "3", "--position", "1001")
    assert code == 2 and "position" in err and "nothing written" in err


def test_offset_adjusts_in_ram_and_commits_to_eeprom(make_sim: MakeSim, capsys: Any) -> None:
    sim = make_sim([5])
    code, out, _ = gaitd(capsys, "offset", "--port", sim.port, "--id", "5", "--adjust", "-20")
    assert code == 0 and "-20 units" in out
    assert sim.servo(5).offset == -20 and sim.servo(5).eeprom.offset == 0
    code, out, _ = gaitd(capsys, "offset", "--port", sim.port, "--id", "5", "--commit", "--json")
    assert code == 0 and as_json(out) == {"id": 5, "offset": -20, "saved": True}
    assert sim.servo(5).eeprom.offset == -20
    code, _, err = gaitd(capsys, "offset", "--port", sim.port, "--id", "5", "--adjust", "200")
    assert code == 2 and "offset" in err and sim.servo(5).offset == -20


def test_limits_show_and_save(make_sim: MakeSim, capsys: Any) -> None:
    sim = make_sim([6])
    code, out, _ = gaitd(capsys, "limits", "--port", sim.port, "--id", "6", "--json")
    assert code == 0 and as_json(out)["angle"] == [0, 1000] and not as_json(out)["saved"]
    code, out, _ = gaitd(
        capsys,
        "limits",
        "--port",
        sim.port,
        "--id",
        "6",
        "--angle",
        "100",
        "900",
        "--vin",
        "6000",
        "13000",
        "--temp",
        "70",
        "--json",
    )
    assert code == 0
    assert as_json(out) == {
        "id": 6,
        "angle": [100, 900],
        "vin_mv": [6000, 13000],
        "temp_max_c": 70,
        "saved": True,
    }
    e = sim.servo(6).eeprom
    assert (e.angle_min, e.angle_max, e.vin_min_mv, e.vin_max_mv, e.temp_max_c) == (
        100,
        900,
        6000,
        13000,
        70,
    )
    code, _, err = gaitd(capsys, "limits", "--port", sim.port, "--id", "6", "--angle", "900", "100")
    assert code == 2 and "below" in err and sim.servo(6).eeprom.angle_min == 100


def test_missing_port_and_absent_servo_are_clear_errors(make_sim: MakeSim, capsys: Any) -> None:
    code, _, err = gaitd(capsys, "scan", "--port", "/dev/ttyNOPE", "--ids", "1")
    assert code == 2 and "cannot open servo bus '/dev/ttyNOPE'" in err
    sim = make_sim([1])
    code, _, err = gaitd(capsys, "read", "--port", sim.port, "--id", "9")
    assert code == 1 and "no answer from servo 9" in err
    with pytest.raises(SystemExit):
        main(["servo", "read", "--port", sim.port, "--id", "300"])
    assert "outside 0..253" in capsys.readouterr().err


def stop(proc: subprocess.Popen[str]) -> int:
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=10)
    counters = json.loads(out)["stopped"]
    assert all(c["collisions"] == 0 for c in counters), counters
    return proc.returncode


def test_gaitd_servo_scan_against_gaitd_servo_sim(
    sim_process: Callable[..., tuple[subprocess.Popen[str], list[Any]]],
    capsys: Any,
    tmp_path: Path,
) -> None:
    eeprom = tmp_path / "servos.json"
    proc, buses = sim_process("--count", "18", "--buses", "2", "--eeprom", str(eeprom))
    assert [b["ids"] for b in buses] == [list(range(1, 10)), list(range(10, 19))]
    code, out, _ = gaitd(capsys, "scan", "--port", buses[1]["port"], "--ids", "9-19", "--json")
    assert code == 0
    assert [s["servo_id"] for s in as_json(out)["servos"]] == list(range(10, 19))
    code, _, _ = gaitd(capsys, "set-id", "--port", buses[0]["port"], "--id", "9", "--new-id", "30")
    assert code == 0
    assert stop(proc) == 0
    proc, buses = sim_process("--count", "18", "--buses", "2", "--eeprom", str(eeprom))
    assert buses[0]["ids"] == [*range(1, 9), 30], "the new ID survived the restart"
    assert stop(proc) == 0
