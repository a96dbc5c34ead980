"""Arming and fault order on the real MIT driver against simulated motors (issue 11 item 6),
and the safety stage's feed-forward reaching the wire (item 5)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from mitservice import mit_quadruped

from controllers.locomotion import JointTargets
from drivers.mit_can.codec import Special, parse_special
from drivers.mit_can.models import MODELS, limits_for
from firmware_host.app import build_locomotion
from firmware_host.modes import Mode
from firmware_host.service import Service, walk_when_standing

# One code of the shipped joints' motor model (12-bit velocity and torque fields): zero
# velocity or torque decodes to within one code of 0.
_SHIPPED_MODEL = MODELS["Table-VIII"]
V_LSB = 2 * _SHIPPED_MODEL.v_max / 4095
T_LSB = 2 * _SHIPPED_MODEL.t_max / 4095


def _walk_then_stop(walked_for: float) -> Any:
    walk = walk_when_standing("walk")
    marks: dict[str, float] = {}

    def script(service: Service) -> None:
        walk(service)
        if service.mode is Mode.WALK:
            marks.setdefault("walk", service.t)
            if service.t - marks["walk"] > walked_for:
                service.request_shutdown()

    return script


def test_no_motor_is_armed_before_init_has_read_every_position() -> None:
    with mit_quadruped() as rig:
        rig.run(duration=30.0, script=_stop_when_standing)
    assert rig.before_loop is not None
    opened = rig.before_loop.sent
    assert opened == {}, "opening the hardware sent frames"
    motors = {(b.name, j.device_id) for b in rig.description.buses
              for j in rig.description.joints_on(b.name)}
    armed_at = next(i for i, t in enumerate(rig.ticks)
                    if any(parse_special(f) is Special.ENTER_MOTOR_MODE
                           for frames in t.sent.values() for f in frames))
    before = rig.ticks[:armed_at]
    # Until the arming step every motor was only asked for its state: zero gains and torque.
    for t in before:
        assert t.mode == "init"
        for (bus, can_id), frames in t.sent.items():
            for data in frames:
                cmd = rig.command(bus, can_id, data)
                assert cmd is not None and cmd.kp == cmd.kd == 0.0, (t.tick, bus, can_id)
                assert abs(cmd.torque) <= T_LSB
    # ... and every motor had answered (its position was known) before any was armed.
    assert motors <= set().union(*(t.replied for t in before))
    # Arming ran between two ticks, after one that ended in init (the record holds the mode
    # the arming step left: the stand-up had begun), and every motor entered motor mode.
    step = rig.ticks[armed_at]
    assert rig.ticks[armed_at - 1].mode == "init" and step.mode == "standup"
    entered = {k for k, frames in step.sent.items()
               if any(parse_special(f) is Special.ENTER_MOTOR_MODE for f in frames)}
    assert entered == motors


def _stop_when_standing(service: Service) -> None:
    if service.mode is Mode.STAND:
        service.request_shutdown()


@pytest.mark.slow
def test_a_joint_lost_in_tick_k_gets_no_new_target_in_tick_k() -> None:
    lost = ("leg0", 3)  # FL_knee
    marks: dict[str, int] = {}

    def script(service: Service) -> None:
        walk(service)
        if service.mode is Mode.WALK and "silenced" not in marks and service.t > 1.5:
            rig.sims[lost[0]].inject(lost[1], silent=True)
            marks["silenced"] = service.tick
        if service.mode is Mode.ESTOP and service.t > 4.0:
            service.request_shutdown()

    walk = walk_when_standing("walk")
    with mit_quadruped(silence_s=1.0) as rig:
        service = rig.run(duration=30.0, script=script)
    assert service.summary.faults and service.summary.faults[0].startswith("FL_knee: no reply")
    k = next(i for i, t in enumerate(rig.ticks) if t.mode == "estop")
    assert rig.ticks[k - 1].mode == "walk" and rig.ticks[k].tick > marks["silenced"]
    previous = [rig.command(*lost, f) for f in rig.ticks[k - 1].sent[lost]]
    now = [rig.command(*lost, f) for f in rig.ticks[k].sent.get(lost, [])]
    # Walking moved the knee until then (it holds still in support, Eq. 5) ...
    walked = [rig.command(*lost, f) for t in rig.ticks[:k] if t.mode == "walk"
              for f in t.sent.get(lost, [])]
    assert previous[-1] is not None
    assert len({c.position for c in walked if c is not None}) > 10
    # ... and in the tick that found it lost it got only the hold: last target, no speed.
    for cmd in now:
        assert cmd is not None and cmd.position == previous[-1].position
        assert abs(cmd.velocity) <= V_LSB


class _WildFeedForward:
    """The real controller, with a feed-forward no joint may follow on every other joint:
    NaN, +inf, -inf, then far past max_speed, by turns (a stand-in for a controller bug)."""

    WILD = (np.nan, np.inf, -np.inf, 1e6)

    def __init__(self, inner: Any) -> None:
        self._inner = inner
        self.given: list[float] = []

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)

    def step(self, dt: float, command: Any, attitude: Any) -> JointTargets:
        out = self._inner.step(dt, command, attitude)
        self.given.append(self.WILD[len(self.given) % 4])
        velocity = out.velocity.copy()
        velocity[:, ::2] = self.given[-1]
        return JointTargets(out.position, velocity)


def test_no_feed_forward_past_max_speed_or_non_finite_reaches_a_motor() -> None:
    with mit_quadruped() as rig:
        loco = _WildFeedForward(build_locomotion(rig.description))
        service = rig.run(duration=30.0, script=_walk_then_stop(1.0), locomotion=loco)
    assert service.summary.faults == [] and service.summary.final_mode == "unloaded"
    assert len(loco.given) > 50  # the controller ran (stand, walk, stop) and the tick held
    index = {(j.bus, j.device_id): i for i, j in enumerate(rig.description.joints)}
    speeds: dict[int, set[float]] = {}
    for t in rig.ticks:
        for (bus, can_id), frames in t.sent.items():
            i = index[(bus, can_id)]
            joint = rig.description.joints[i]
            v_lsb = 2 * limits_for(joint.motor_model).v_max / 4095
            for data in frames:
                cmd = rig.command(bus, can_id, data)
                if cmd is None:
                    continue
                assert abs(cmd.velocity) <= joint.max_speed + v_lsb, (t.tick, joint.name)
                if i % 2 == 0:
                    speeds.setdefault(i, set()).add(round(abs(cmd.velocity) / v_lsb))
    # The wild joints got either no feed-forward (NaN, inf) or exactly max_speed (1e6).
    for i, seen in speeds.items():
        joint = rig.description.joints[i]
        v_lsb = 2 * limits_for(joint.motor_model).v_max / 4095
        top = joint.max_speed / v_lsb  # codes are offset binary: a value decodes to ±1 code
        assert all(c <= 1 or abs(c - top) <= 1 for c in seen), (joint.name, seen)
