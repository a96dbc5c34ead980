"""The operator's command is one GaitCommand, built when a command changes, not per tick;
the joint limits are one object, shared by the controller and the safety stage."""

from __future__ import annotations

from typing import Any

from mitservice import mit_quadruped

from controllers.locomotion import GaitCommand, JointTargets
from firmware_host.app import build_locomotion
from firmware_host.modes import Mode
from firmware_host.service import Service, walk_when_standing


class _Given:
    """The real controller, keeping every command it is handed (alive, so ids stay unique)."""

    def __init__(self, inner: Any) -> None:
        self._inner = inner
        self.commands: list[GaitCommand] = []

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)

    def step(self, dt: float, command: GaitCommand, attitude: Any) -> JointTargets:
        self.commands.append(command)
        out: JointTargets = self._inner.step(dt, command, attitude)
        return out


def test_the_controller_gets_a_new_command_only_when_a_command_changes_it() -> None:
    walk = walk_when_standing("walk")
    marks: dict[str, float] = {}

    def script(service: Service) -> None:
        walk(service)
        if service.mode is Mode.WALK:
            marks.setdefault("walk", service.t)
            if service.t - marks["walk"] > 0.5 and "speed" not in marks:
                marks["speed"] = service.t
                assert service.command("speed", {"speed": 1.5})[0]
            if service.t - marks["walk"] > 1.0:
                service.request_shutdown()

    with mit_quadruped() as rig:
        loco = _Given(build_locomotion(rig.description))
        service = rig.run(duration=30.0, script=script, locomotion=loco)
    assert service.summary.faults == [] and service.summary.final_mode == "unloaded"
    assert len(loco.commands) > 50  # walked, changed speed, stopped
    built = {id(c): c for c in loco.commands}.values()
    # Walking (the walk comes on the first standing tick), walking faster after the speed
    # command, then standing at that speed through the stop: three objects in all.
    assert sorted((c.speed, c.walking) for c in built) == [(1.0, True), (1.5, False),
                                                           (1.5, True)]


def test_the_safety_stage_clamps_to_the_controllers_own_limits() -> None:
    with mit_quadruped() as rig:
        service = rig.run(duration=0.1)
    limits = service.locomotion.layout.limits
    assert service.safety.limits is limits  # one JointLimits, built once from the description
    lower = [j.lower for j in rig.description.joints]
    assert limits.lower.tolist() == lower and not limits.lower.flags.writeable
