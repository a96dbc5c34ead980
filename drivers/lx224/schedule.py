"""Which read the LX-224HV driver sends next (the read half of docs/design.md §2 step 5).

Positions go round-robin over the servos; every ``telemetry_every``-th slot reads voltage
or temperature instead (alternating, round-robin too). After a missed reply the same servo
is asked again at once, with another command, so that the missed reply arriving late
cannot pass for the answer to the retry. A sweep (start-up) reads each position once.
"""

from __future__ import annotations

from collections import deque

from drivers.lx224.protocol import LxCommand


class ReadSchedule:
    """Read order for ``n`` servos (indices 0..n−1); pure bookkeeping, no I/O."""

    def __init__(self, n: int, telemetry_every: int) -> None:
        self.n = n
        self.telemetry_every = telemetry_every
        self._position = 0
        self._telemetry = 0
        self._slot = 0
        self._retry: tuple[int, LxCommand] | None = None
        self._sweep: deque[int] | None = None

    @property
    def sweeping(self) -> bool:
        return self._sweep is not None

    def sweep(self, on: bool) -> None:
        """Start (every position once, in order) or end a sweep."""
        self._sweep = deque(range(self.n)) if on else None
        self._retry = None

    @property
    def sweep_done(self) -> bool:
        return not self._sweep

    def next(self) -> tuple[int, LxCommand] | None:
        """The read to send next (servo index, command); None when a sweep is done."""
        if self._sweep is not None:
            return (self._sweep[0], LxCommand.POS_READ) if self._sweep else None
        if self._retry is not None:
            return self._retry
        every = self.telemetry_every
        if every and self._slot % every == every - 1:
            k = self._telemetry
            return k // 2, LxCommand.VIN_READ if k % 2 == 0 else LxCommand.TEMP_READ
        return self._position, LxCommand.POS_READ

    def sent(self, index: int, command: LxCommand) -> None:
        """``next()`` went out: move on."""
        if self._sweep is not None:
            self._sweep.popleft()
        elif self._retry is not None:
            self._retry = None
        elif command is LxCommand.POS_READ:
            self._position = (index + 1) % self.n
            self._slot += 1
        else:
            self._telemetry = (self._telemetry + 1) % (2 * self.n)
            self._slot += 1

    def missed(self, index: int, command: LxCommand, consecutive: int) -> None:
        """A reply was missed: on the first miss in a row, retry with another command."""
        if consecutive == 1 and self._sweep is None:
            other = LxCommand.TEMP_READ if command is LxCommand.POS_READ else LxCommand.POS_READ
            self._retry = (index, other)
