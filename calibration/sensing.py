"""When the controller sees the trunk's attitude in the twin's episodes: as the robot's IMU
delivers it, not at the instant the twin knows it.

On the robot the vestibular feedback (§4.1, Eq. 11–13) runs on an attitude that is some
milliseconds old: the IMU samples at its output rate, the sample's bytes cross the serial
line, and the next control tick reads the newest sample that has arrived. The shipped
quadruped's BNO08x in UART-RVC mode samples at 100 Hz and sends 19 bytes at 115200 baud
(1.65 ms), so the controller acts on an attitude 1.65–11.65 ms old. Feedback
gains that hold the body with the attitude of the same tick can topple it at 12–16 ms
(docs/twin.md), so the episodes that tune and measure them see the attitude this late.

:class:`ImuTiming` is the sensor's timing; :class:`SampledAttitude` keeps the samples a
run takes on the physics clock and answers what a tick at time t has received;
:class:`SensedTwins` steps a batch of twins tick by tick with that sensor in the loop,
as every experiment (tuning, the paper's, heading, pushes) runs them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from drivers.imu import bno08x_rvc, witmotion
from sim_stub.twin.batch import TwinBatch

FloatArray = npt.NDArray[np.float64]

_BITS_PER_BYTE = 10  # 8N1


@dataclass(frozen=True)
class ImuTiming:
    """An IMU that samples every ``1 / rate_hz`` s and whose sample is readable
    ``transfer`` s after it was taken (its bytes on the line)."""

    rate_hz: float
    transfer: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"an IMU rate must be a positive number of Hz, got {self.rate_hz!r}")
        if not (math.isfinite(self.transfer) and self.transfer >= 0):
            raise ValueError(f"a transfer time must be ≥ 0 s, got {self.transfer!r}")

    @classmethod
    def of(cls, protocol: str, baud: int, rate_hz: float) -> ImuTiming:
        """The timing of a ``protocol`` sensor ("bno08x-rvc", "witmotion") at ``baud``
        sending ``rate_hz`` samples a second (a WitMotion sample: its four frames)."""
        frames = {"bno08x-rvc": bno08x_rvc.FRAME_LENGTH, "witmotion": 4 * witmotion.FRAME_LENGTH}
        if protocol not in frames:
            raise ValueError(f"unknown IMU protocol {protocol!r}; known: {', '.join(frames)}")
        return cls(rate_hz, frames[protocol] * _BITS_PER_BYTE / baud)


class SampledAttitude:
    """The samples an IMU of ``timing`` takes of a batch's attitude, on the physics clock.

    :meth:`offer` the attitude (batch, 3) at each physics time t (from 0, in the same steps
    throughout); it is kept when t reaches the next sample instant. :meth:`seen` is the
    newest sample readable at time t: taken at least ``timing.transfer`` s before it (the
    first sample, at t = 0, before that).
    """

    def __init__(self, timing: ImuTiming) -> None:
        self._period = 1.0 / timing.rate_hz
        self._transfer = timing.transfer
        self._samples: list[tuple[float, FloatArray]] = []  # (taken at, attitude)
        self._next = 0.0

    def offer(self, t: float, attitude: FloatArray) -> None:
        if t + 1e-9 >= self._next:
            self._samples.append((t, np.array(attitude, dtype=float)))
            self._next = (math.floor((t + 1e-9) / self._period) + 1) * self._period
            del self._samples[:-2 - math.ceil(self._transfer / self._period)]

    def seen(self, t: float) -> FloatArray:
        if not self._samples:
            raise RuntimeError("no attitude was offered yet")
        ready = [a for taken, a in self._samples if taken + self._transfer <= t + 1e-9]
        return ready[-1] if ready else self._samples[0][1]


IMU_RATE_HZ = 100.0
"""The rate a described IMU samples at: the BNO08x RVC's fixed rate, and the one the
simulated world runs either sensor at (a description has no rate key)."""

# The shipped descriptions' [imu] tables.
SHIPPED_IMU: dict[str, ImuTiming] = {
    "hexapod": ImuTiming.of("witmotion", 115200, IMU_RATE_HZ),
    "quadruped": ImuTiming.of("bno08x-rvc", 115200, IMU_RATE_HZ),
}


class SensedTwins:
    """A :class:`~sim_stub.twin.batch.TwinBatch` stepped one control tick at a time, whose
    controller sees the trunks' attitude as the robot's IMU of ``timing`` delivers it.

    Each :meth:`tick` holds the joint targets for ``1 / rate_hz`` s in whole physics steps,
    offering the attitude to the IMU after every step; :attr:`attitude_seen` is what the
    next tick's controller gets. Call :meth:`start` after the twins' ``reset``.
    """

    def __init__(self, sims: TwinBatch, timing: ImuTiming, rate_hz: float) -> None:
        self.sims = sims
        self._timing = timing
        self._substeps = round(1.0 / rate_hz / sims.timestep)
        self._imu = SampledAttitude(timing)
        self._step = 0

    def start(self) -> None:
        """The IMU's first sample: the twins as they are now, at time 0."""
        self._imu = SampledAttitude(self._timing)
        self._step = 0
        self._imu.offer(0.0, self.sims.attitude)

    @property
    def attitude_seen(self) -> FloatArray:
        """Roll, pitch, yaw per row [rad], (batch, 3), as the controller receives them now."""
        return self._imu.seen(self._step * self.sims.timestep)

    def tick(self, position: FloatArray, velocity: FloatArray | None) -> None:
        for _ in range(self._substeps):
            self.sims.step(1, position, velocity)
            self._step += 1
            self._imu.offer(self._step * self.sims.timestep, self.sims.attitude)
