"""Assemble the service from a description: controller, hardware, links (``run`` and ``sim``)."""

from __future__ import annotations

from dataclasses import replace

from controllers.gaits import GaitPreset, gaits_for
from controllers.layout import JointSpec, LegSpec, RobotLayout
from controllers.locomotion import FeedbackGains, Locomotion
from firmware_host.description.model import RobotDescription
from firmware_host.description.reader import ConfigError
from firmware_host.description.suggest import did_you_mean, toml_value


def layout_of(description: RobotDescription) -> RobotLayout:
    """The controller's view of the robot (docs/design.md §3): legs, joints, joint scaling."""
    legs = tuple(LegSpec(leg.name, leg.side, leg.position) for leg in description.legs)
    joints = tuple(
        JointSpec(
            j.name, j.leg, j.role, j.neutral, j.direction, j.scale, j.lower, j.upper, j.max_speed
        )
        for j in description.joints
    )
    return RobotLayout(legs, joints)


def build_locomotion(description: RobotDescription, batch: int = 1) -> Locomotion:
    """The controller for ``description``: its layout, the paper's presets for its legs,
    and the description's feedback gains where it gives them (``[feedback.<gait>]``)."""
    return Locomotion(layout_of(description), gaits_of(description), batch=batch,
                      gait=description.default_gait)


def gaits_of(description: RobotDescription) -> dict[str, GaitPreset]:
    """The paper's presets for the legs of ``description`` with its ``[feedback.<gait>]``
    gains; ConfigError for a table naming no gait, or a default gait that is none."""
    layout = layout_of(description)
    gaits = gaits_for(layout)
    for gait, gains in description.feedback:
        if gait not in gaits:
            raise ConfigError(
                description.source,
                f"feedback.{gait}",
                f"unknown gait; known gaits: {', '.join(gaits)}" + did_you_mean(gait, gaits, str),
            )
        gaits[gait] = replace(gaits[gait], gains=FeedbackGains(gains.kp, gains.kr, gains.ky))
    if description.default_gait not in gaits:
        raise ConfigError(
            description.source,
            "robot.default_gait",
            f"{toml_value(description.default_gait)} is not one of: {', '.join(gaits)}"
            + did_you_mean(description.default_gait, gaits, toml_value),
        )
    return gaits
