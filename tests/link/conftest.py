"""Fixtures of the Zenoh link tests: test robots and operator sessions that always close."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest
import zenoh
from linkrig import BareLink, TestRobot
from loopback import free_port

from firmware_host.link import OperatorConfig, OperatorLink


@pytest.fixture
def robots() -> Iterator[Callable[..., TestRobot]]:
    """Factory of running test robots: ``robots("hexapod")`` on a fresh loopback port."""
    opened: list[TestRobot] = []

    def start(robot_id: str = "hexapod", port: int | None = None, **kwargs: Any) -> TestRobot:
        robot = TestRobot(robot_id, port or free_port(), **kwargs)
        opened.append(robot)
        return robot

    yield start
    for robot in opened:
        robot.close()


@pytest.fixture
def robot(robots: Callable[..., TestRobot]) -> TestRobot:
    return robots("hexapod")


@pytest.fixture
def operators() -> Iterator[Callable[..., OperatorLink]]:
    """Factory of operator sessions dialling the given endpoints."""
    opened: list[OperatorLink] = []

    def open_(*endpoints: str, require_peer: bool = True) -> OperatorLink:
        op = OperatorLink.open(OperatorConfig.from_cli(endpoints, None), require_peer)
        opened.append(op)
        return op

    yield open_
    for op in opened:
        op.close()


@pytest.fixture
def operator(robot: TestRobot, operators: Callable[..., OperatorLink]) -> OperatorLink:
    return operators(robot.endpoint)


@pytest.fixture
def raw_session_factory() -> Iterator[Callable[[str], zenoh.Session]]:
    """Bare Zenoh sessions dialling an endpoint, for traffic no well-behaved client sends."""
    opened: list[zenoh.Session] = []

    def open_(endpoint: str) -> zenoh.Session:
        opened.append(zenoh.open(OperatorConfig.from_cli([endpoint], None).zenoh_config()))
        return opened[-1]

    yield open_
    for session in opened:
        session.close()


@pytest.fixture
def raw_session(
    robot: TestRobot, raw_session_factory: Callable[[str], zenoh.Session]
) -> zenoh.Session:
    return raw_session_factory(robot.endpoint)


@pytest.fixture
def bare() -> Iterator[Callable[..., BareLink]]:
    opened: list[BareLink] = []

    def open_(**table: Any) -> BareLink:
        opened.append(BareLink(table))
        return opened[-1]

    yield open_
    for item in opened:
        item.close()
