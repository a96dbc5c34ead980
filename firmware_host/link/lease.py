"""The dead-man command lease (issue 6, "Dead-man").

An operator who starts walking with ``cmd/walk {"lease": T}`` must have some command of
theirs accepted at least every ``T`` seconds (``cmd/renew {}`` does nothing else). If the
lease runs out, :meth:`CommandLease.expired` reports it once and the service stops and
stands the robot. ``stand``, ``stop``, ``rest`` and ``estop`` end the lease; a ``walk``
without a lease walks until told otherwise.
"""

from __future__ import annotations

from collections.abc import Mapping

ENDS_LEASE = frozenset({"stand", "stop", "rest", "estop"})


class CommandLease:
    """Deadline of the current walking lease, in seconds on the link's monotonic clock."""

    def __init__(self) -> None:
        self._length: float | None = None
        self._deadline = 0.0

    @property
    def active(self) -> bool:
        return self._length is not None

    @property
    def deadline(self) -> float | None:
        """When the lease runs out (s), or ``None`` without a lease."""
        return self._deadline if self._length is not None else None

    def accepted(self, verb: str, args: Mapping[str, object], now: float) -> None:
        """Account for command ``verb`` accepted at ``now`` (s)."""
        if verb == "walk":
            lease = args.get("lease")
            self._length = float(lease) if isinstance(lease, int | float) else None
        elif verb in ENDS_LEASE:
            self._length = None
        if self._length is not None:
            self._deadline = now + self._length

    def expired(self, now: float) -> bool:
        """``True`` once when the lease has run out at ``now`` (s); the lease then ends."""
        if self._length is None or now < self._deadline:
            return False
        self._length = None
        return True
