"""``gaitd servo sim``: simulated LX-224HV servos on pseudo-terminals, until Ctrl-C.

Prints each bus's tty path (one JSON object with ``--json``) so a person, a test or a
benchmark can point ``gaitd servo ...`` or the driver at it. SIGUSR1 prints each bus's
counters (collisions, …) as one JSON line, and so does stopping (key ``stopped``). With
``--eeprom`` the servos' saved values persist across runs (one JSON file per bus).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from pathlib import Path
from types import FrameType

from sim_stub.lx224_bus import SimServoBus


def register(tools: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    text = "serve simulated servos on pseudo-terminals until Ctrl-C"
    sim = tools.add_parser(
        "sim",
        help=text,
        description=(
            f"{text.capitalize()}. Prints the tty path of each bus; point "
            "'gaitd servo ... --port PATH' or a robot description at it."
        ),
    )
    sim.add_argument("--count", type=int, default=18, help="servos in all (default 18)")
    sim.add_argument("--first-id", type=int, default=1, help="ID of the first servo (default 1)")
    sim.add_argument("--buses", type=int, default=1, help="split the servos over N buses")
    sim.add_argument(
        "--eeprom",
        type=Path,
        metavar="FILE",
        help="keep saved values in FILE (bus k > 0 uses FILE.k)",
    )
    sim.add_argument("--echo", action="store_true", help="simulate an adapter that echoes")
    sim.add_argument("--json", action="store_true", help="print one JSON object")
    sim.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if not 1 <= args.buses <= args.count or args.first_id < 0 or args.first_id + args.count > 254:
        print("gaitd servo sim: need 1 <= buses <= count and IDs within 0..253")
        return 2
    groups = _split(list(range(args.first_id, args.first_id + args.count)), args.buses)
    stop, wake = threading.Event(), threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        if signum != signal.SIGUSR1:
            stop.set()
        wake.set()

    previous = {
        s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGUSR1)
    }
    sims: list[SimServoBus] = []
    try:
        for k, ids in enumerate(groups):
            path = args.eeprom if k == 0 or args.eeprom is None else Path(f"{args.eeprom}.{k}")
            sims.append(SimServoBus(ids, eeprom_path=path, echo=args.echo))
            sims[-1].start()
        if args.json:
            buses = [{"port": s.port, "ids": [x.servo_id for x in s.servos]} for s in sims]
            print(json.dumps({"buses": buses}), flush=True)
        else:
            for k, s in enumerate(sims):
                ids = [x.servo_id for x in s.servos]
                print(f"bus {k}: {s.port}  servos {_ranges(ids)}", flush=True)
            print("serving; Ctrl-C to stop", flush=True)
        while True:
            wake.wait()
            wake.clear()
            key = "stopped" if stop.is_set() else "counters"
            print(json.dumps({key: [_counters(s) for s in sims]}), flush=True)
            if stop.is_set():
                break
    except ValueError as err:
        print(f"gaitd servo sim: {err}")
        return 2
    finally:
        for sim in sims:
            sim.close()
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    return 0


def _counters(sim: SimServoBus) -> dict[str, object]:
    return {
        "port": sim.port,
        "collisions": sim.collisions,
        "reply_clashes": sim.reply_clashes,
        "frames_heard": sim.frames_heard,
        "replies_sent": sim.replies_sent,
    }


def _ranges(ids: list[int]) -> str:
    return f"{min(ids)}-{max(ids)}" if len(set(ids)) > 1 else str(ids[0])


def _split(ids: list[int], buses: int) -> list[list[int]]:
    size, extra = divmod(len(ids), buses)
    out, start = [], 0
    for k in range(buses):
        end = start + size + (1 if k < extra else 0)
        out.append(ids[start:end])
        start = end
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m firmware_host.verbs.servo_sim [ARGS]`` = ``gaitd servo sim [ARGS]``,
    without importing every other verb (a quick start for benchmarks)."""
    parser = argparse.ArgumentParser(prog="gaitd servo")
    register(parser.add_subparsers(dest="tool", required=True))
    args = parser.parse_args(["sim", *(sys.argv[1:] if argv is None else argv)])
    code: int = args.func(args)
    return code


if __name__ == "__main__":
    sys.exit(main())
