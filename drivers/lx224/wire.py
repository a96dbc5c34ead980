"""LX serial bus-servo wire format: framing, checksum and a resynchronising stream parser.

Implements §1 of ``docs/ref/lx224hv.md`` (the Hiwonder/LewanSoul bus
servo protocol [P])::

    0x55 0x55 | ID | Length | Cmd | P1 … Pn | Checksum

- ID 0–253 addresses one servo, 254 (0xFE) is broadcast; 255 never occurs.
- Length counts Length, Cmd, the parameters and the checksum: Length = n + 3. No command
  of the protocol carries more than four parameters, so Length is 3–7; anything else is
  not a frame.
- Checksum = ``~(ID + Length + Cmd + P1 + … + Pn) & 0xFF``; the header is excluded.

This module knows nothing about what commands mean (that is ``protocol``) and does no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass, field

HEADER = b"\x55\x55"
BROADCAST_ID = 0xFE
MAX_SERVO_ID = 0xFD
MIN_LENGTH = 3
MAX_LENGTH = 7
MAX_PARAMS = MAX_LENGTH - 3


def checksum(body: bytes | bytearray | memoryview) -> int:
    """The checksum byte of ``body`` = ID, Length, Cmd and parameters (header excluded)."""
    return ~sum(body) & 0xFF


@dataclass(frozen=True, slots=True)
class Frame:
    """One packet: ``servo_id`` 0–254, ``command`` 0–255, ``params`` 0–4 bytes."""

    servo_id: int
    command: int
    params: bytes = b""

    def __post_init__(self) -> None:
        if not 0 <= self.servo_id <= BROADCAST_ID:
            raise ValueError(f"servo ID {self.servo_id} outside 0..{BROADCAST_ID}")
        if not 0 <= self.command <= 0xFF:
            raise ValueError(f"command byte {self.command} outside 0..255")
        if len(self.params) > MAX_PARAMS:
            raise ValueError(f"{len(self.params)} parameter bytes; a frame carries at most 4")

    @property
    def length(self) -> int:
        """The Length byte: parameter count + 3."""
        return len(self.params) + 3

    def encode(self) -> bytes:
        """The frame's bytes on the wire, header and checksum included."""
        body = bytes((self.servo_id, self.length, self.command)) + self.params
        return HEADER + body + bytes((checksum(body),))


@dataclass(frozen=True, slots=True)
class ParseResult:
    """What :func:`parse_frames` found in a buffer.

    ``frames[k]`` ended just before ``ends[k]`` (an index into the buffer). The caller drops
    ``buffer[:consumed]``; what follows may be the start of a frame still arriving.
    ``checksum_errors`` counts well-formed headers whose checksum failed; ``discarded``
    counts bytes that belonged to no frame (noise, bad frames, partial frames).
    """

    frames: list[Frame] = field(default_factory=list)
    ends: list[int] = field(default_factory=list)
    consumed: int = 0
    checksum_errors: int = 0
    discarded: int = 0


def parse_frames(buffer: bytes | bytearray) -> ParseResult:
    """Extract every complete, valid frame from ``buffer``, resynchronising on garbage.

    At each ``55 55`` the parser checks the ID (≤ 254) and Length (3–7) before waiting for
    the rest; a candidate that fails either check, or whose checksum fails once complete,
    is skipped one byte at a time, so a real frame that starts inside it is still found.
    It never raises and accepts no frame with a bad checksum or an impossible length.
    """
    frames: list[Frame] = []
    ends: list[int] = []
    errors = 0
    discarded = 0
    size = len(buffer)
    pos = 0
    while True:
        start = buffer.find(HEADER, pos)
        if start < 0:
            # A lone trailing 0x55 may be the first header byte of the next frame.
            keep = 1 if size > pos and buffer[size - 1] == 0x55 else 0
            discarded += size - keep - pos
            return ParseResult(frames, ends, size - keep, errors, discarded)
        discarded += start - pos
        if start + 4 > size:
            return ParseResult(frames, ends, start, errors, discarded)
        servo_id = buffer[start + 2]
        length = buffer[start + 3]
        if servo_id > BROADCAST_ID or not MIN_LENGTH <= length <= MAX_LENGTH:
            pos = start + 1
            discarded += 1
            continue
        end = start + 3 + length
        if end > size:
            return ParseResult(frames, ends, start, errors, discarded)
        if checksum(buffer[start + 2 : end - 1]) != buffer[end - 1]:
            errors += 1
            pos = start + 1
            discarded += 1
            continue
        frames.append(Frame(servo_id, buffer[start + 4], bytes(buffer[start + 5 : end - 1])))
        ends.append(end)
        pos = end
