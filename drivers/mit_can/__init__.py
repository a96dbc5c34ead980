"""MIT-protocol (Mini Cheetah / CubeMars AK) CAN actuators on python-can (issue 4).

Layers (STYLE §1): :mod:`.codec` is the wire format, :mod:`.models` the motor ranges and
joint description, :mod:`.driver` the bus driver with its :mod:`.health` bookkeeping,
:mod:`.sequences` the blocking safe sequences, :mod:`.budget` the start-up bus budget.
"""

from drivers.mit_can.budget import BudgetReport, BusLoad, check_bus_budget, frame_bits
from drivers.mit_can.driver import MitCanDriver
from drivers.mit_can.health import BusHealth, DriverHealth, MotorHealth
from drivers.mit_can.models import MODELS, MotorJoint, MotorLimits, limits_for

__all__ = [
    "MODELS",
    "BudgetReport",
    "BusHealth",
    "BusLoad",
    "DriverHealth",
    "MitCanDriver",
    "MotorHealth",
    "MotorJoint",
    "MotorLimits",
    "check_bus_budget",
    "frame_bits",
    "limits_for",
]
