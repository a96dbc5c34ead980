"""Per-frame cost of the wire codecs on the fast path, against the wire time of one frame.

MIT CAN (docs/ref/mit-can.md §1), one AK80-9 joint with a sign flip and a zero offset:

- **command encode**: joint-unit targets → the 8-byte command frame, as the driver's burst
  encodes them (a tenth of the inputs out of range, so the clamps are exercised);
- **reply decode**: an 8-byte reply → the motor's unwrapped joint position, velocity and
  torque, as the driver books every reply;
- the same two through the spec-literal reference functions of the codec (motor units);
- **command + reply**: one motor's share of a tick, both through the driver (its wire time
  is both frames').

LX-224HV (docs/ref/lx224hv.md §1–2), 18 servos on one bus:

- **MOVE_TIME_WRITE batch**: joint radians → all 18 frames as one byte string, per frame;
- the same through the table-driven ``encode_request``, one frame at a time;
- **POS_READ reply**: an 8-byte reply → its value (``parse_frames`` then ``decode_reply``).

Each row times blocks of calls in CPU time of the calling thread (a block's time over its
size is one sample), so neither the clock nor other processes add to a frame; median and
p99 are over the blocks. ``frames/s`` is one core at the
median; ``/wire`` is the median over the frame's wire time: a worst-case 8-byte CAN frame
at 1 Mbit/s is 135 µs, a 10-byte MOVE_TIME_WRITE at 115200 baud 8N1 868 µs, an 8-byte
POS_READ reply 694 µs. No timing is asserted.

    python benchmarks/bench_codec.py [--quick]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

from drivers.lx224.joints import JointMap, ServoJoint
from drivers.lx224.protocol import LxCommand, decode_reply, encode_reply, encode_request
from drivers.lx224.timing import MOVE_BYTES, READ_REPLY_BYTES, byte_time
from drivers.lx224.wire import parse_frames
from drivers.mit_can.budget import frame_bits
from drivers.mit_can.codec import CommandEncoder, pack_command, pack_reply, unpack_reply
from drivers.mit_can.health import MotorTrack
from drivers.mit_can.models import MotorJoint

CAN_BITRATE = 1_000_000
LX_BAUD = 115200
N_SERVOS = 18
BLOCK = 100  # calls per timed block


def _blocks(run: Callable[[], None], calls: int, blocks: int) -> np.ndarray:
    """Seconds per call of ``run`` (which makes ``calls`` calls), one sample per block."""
    run()  # warm-up
    samples = np.empty(blocks)
    for b in range(blocks):
        t0 = time.thread_time()
        run()
        samples[b] = (time.thread_time() - t0) / calls
    return samples


def mit_rows(blocks: int, rng: np.random.Generator) -> list[tuple[str, np.ndarray, float]]:
    joint = MotorJoint(
        can_id=1, name="knee", lower=-2.0, upper=2.5, kp=40.0, kd=1.0, sign=-1, zero_offset=0.3
    )
    lim = joint.motor_limits
    n = BLOCK
    q = rng.uniform(-2.2, 2.7, n).tolist()  # about a tenth beyond the joint limits
    v = rng.uniform(-55.0, 55.0, n).tolist()
    kp = rng.uniform(0.0, 550.0, n).tolist()
    kd = rng.uniform(0.0, 5.5, n).tolist()
    t = rng.uniform(-20.0, 20.0, n).tolist()
    inputs = list(zip(q, v, kp, kd, t, strict=True))
    frame = CommandEncoder(joint).frame

    def encode_fast() -> None:
        for a, b, c, d, e in inputs:
            frame(a, b, c, d, e)

    def encode_reference() -> None:
        for a, b, c, d, e in inputs:
            pack_command(lim, position=a, velocity=b, kp=c, kd=d, torque=e)

    replies = [
        pack_reply(lim, 1, p, w, x, temperature=40, error_code=0)
        for p, w, x in zip(
            rng.uniform(-12.0, 12.0, n),
            rng.uniform(-50, 50, n),
            rng.uniform(-18, 18, n),
            strict=True,
        )
    ]
    track = MotorTrack(joint)
    on_reply = track.on_reply

    def decode_fast() -> None:
        for data in replies:
            on_reply(data, 0.0)

    def decode_reference() -> None:
        for data in replies:
            unpack_reply(lim, data)

    def pair_fast() -> None:  # one motor's share of a tick: its command and its reply
        for (a, b, c, d, e), data in zip(inputs, replies, strict=True):
            frame(a, b, c, d, e)
            on_reply(data, 0.0)

    wire = frame_bits(8) / CAN_BITRATE
    return [
        ("MIT command encode (driver)", _blocks(encode_fast, n, blocks), wire),
        ("MIT command encode (reference)", _blocks(encode_reference, n, blocks), wire),
        ("MIT reply decode (driver)", _blocks(decode_fast, n, blocks), wire),
        ("MIT reply decode (reference)", _blocks(decode_reference, n, blocks), wire),
        ("MIT command + reply (driver)", _blocks(pair_fast, n, blocks), 2 * wire),
    ]


def lx_rows(blocks: int, rng: np.random.Generator) -> list[tuple[str, np.ndarray, float]]:
    ids = list(range(1, N_SERVOS + 1))
    joints = [ServoJoint(servo_id=i, name=f"s{i}", lower=-1.0, upper=1.0) for i in ids]
    jmap = JointMap(joints, 0.02)
    batches = [rng.uniform(-1.1, 1.1, N_SERVOS) for _ in range(BLOCK // 10)]

    def batch_fast() -> None:
        for radians in batches:
            jmap.encode_moves(radians)

    units = [int(u) for u in rng.integers(0, 1001, BLOCK)]

    def encode_reference() -> None:
        for k, u in enumerate(units):
            encode_request(ids[k % N_SERVOS], LxCommand.MOVE_TIME_WRITE, u, 20)

    replies = [encode_reply(ids[k % N_SERVOS], LxCommand.POS_READ, u) for k, u in enumerate(units)]

    def decode() -> None:
        for data in replies:
            decode_reply(parse_frames(data).frames[0])

    bt = byte_time(LX_BAUD)
    per_batch = len(batches) * N_SERVOS
    return [
        (
            "LX MOVE_TIME_WRITE batch (driver)",
            _blocks(batch_fast, per_batch, blocks),
            MOVE_BYTES * bt,
        ),
        (
            "LX MOVE_TIME_WRITE (reference)",
            _blocks(encode_reference, BLOCK, blocks),
            MOVE_BYTES * bt,
        ),
        ("LX POS_READ reply decode", _blocks(decode, BLOCK, blocks), READ_REPLY_BYTES * bt),
    ]


def table(rows: list[tuple[str, np.ndarray, float]]) -> str:
    lines = [
        f"{'case, per frame':<36} {'median µs':>10} {'p99 µs':>8} {'frames/s':>10} "
        f"{'wire µs':>8} {'/wire':>7}",
    ]
    for name, samples, wire_s in rows:
        median = float(np.median(samples))
        p99 = float(np.percentile(samples, 99))
        lines.append(
            f"{name:<36} {median * 1e6:>10.2f} {p99 * 1e6:>8.2f} {1 / median:>10,.0f} "
            f"{wire_s * 1e6:>8.1f} {median / wire_s:>7.2%}"
        )
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a short run (for the test)")
    args = parser.parse_args()
    blocks = 50 if args.quick else 2000
    rng = np.random.default_rng(13)
    print(f"Wire codecs per frame, blocks of {BLOCK} calls, {blocks} blocks per row")
    print(table(mit_rows(blocks, rng) + lx_rows(blocks, rng)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
