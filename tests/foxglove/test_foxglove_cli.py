"""``gaitd foxglove``'s command line: the extra it needs, bad arguments refused clearly
before anything is served (issue 14)."""

from __future__ import annotations

from pathlib import Path

from cliprobe import modules_after
from loopback import free_endpoint

from firmware_host.description.load import shipped_description_path


def run(argv: list[str], blocked: tuple[str, ...] = ()) -> tuple[int, str, bool]:
    """``gaitd ARGV`` in a fresh interpreter; its exit code, stderr and whether it imported
    foxglove-sdk."""
    rc, err, imported = modules_after(argv, blocked, watched=("foxglove",))
    return rc, err, bool(imported)


def nobody() -> list[str]:
    return ["--connect", free_endpoint(), "--timeout", "0.5"]


def test_help_does_not_load_foxglove_sdk() -> None:
    for argv in (["foxglove", "--help"], ["urdf", "--help"], ["--help"]):
        rc, _, imported = run(argv)
        assert rc == 0 and not imported, argv


def test_without_foxglove_sdk_it_names_the_extra_to_install() -> None:
    rc, err, _ = run(["foxglove", "--robot", "hexapod", *nobody()], blocked=("foxglove",))
    assert rc == 2 and "Traceback" not in err
    assert err.strip() == ("gaitd: gaitd foxglove needs foxglove, which is not installed: "
                           "pip install 'gaitd[live]'")


def test_a_port_out_of_range_is_refused() -> None:
    rc, err, _ = run(["foxglove", "--robot", "hexapod", "--port", "70000", *nobody()])
    assert rc == 2 and err.strip() == "gaitd foxglove: --port 70000 is not a TCP port (0-65535)"


def test_a_robot_that_is_not_shipped_needs_its_description() -> None:
    rc, err, _ = run(["foxglove", "--robot", "hexa1", *nobody()])
    assert rc == 2 and "ws://" not in err
    assert "robot 'hexa1' is not a shipped robot" in err and "--config FILE" in err


def test_a_bad_description_is_refused_with_its_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(shipped_description_path("hexapod").read_text().replace(
        "rate_hz = 50.0", "rate_hz = -1.0"))
    assert bad.read_text() != shipped_description_path("hexapod").read_text()
    rc, err, _ = run(["foxglove", "--robot", "hexapod", "--config", str(bad), *nobody()])
    assert rc == 2 and "bad.toml" in err and "rate_hz" in err and "ws://" not in err
    assert "Traceback" not in err
