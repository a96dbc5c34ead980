"""Run by test_calib_cluster.py in a process of its own (Ray's threads and children stay
out of the test process): a tune on a local Ray of 2 workers in which one worker's
process is SIGKILLed while generation 2 runs. Prints one JSON line: the history, the
actors' pids before and after, when the kill and the generations happened, and every
listening socket of this process's descendants."""

from __future__ import annotations

import ipaddress
import json
import os
import signal
import sys
import threading
import time
from dataclasses import asdict
from pathlib import Path

from calibration.cluster import RayExecutor
from calibration.de import Generation
from calibration.tuning import EpisodeSpec, tune

RUN = {"generations": 3, "population": 10, "episode": 3.0, "seed": 5}


def _descendants(root: int) -> set[int]:
    parents: dict[int, int] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parents[int(stat.parent.name)] = int(fields[1])
    found, frontier = set(), {root}
    while frontier:
        frontier = {p for p, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def listening(pids: set[int]) -> list[str]:
    """host:port of every listening TCP socket the processes ``pids`` hold."""
    inodes: set[str] = set()
    for pid in pids:
        try:
            for fd in Path(f"/proc/{pid}/fd").iterdir():
                target = str(fd.readlink())
                if target.startswith("socket:["):
                    inodes.add(target[8:-1])
        except OSError:
            continue
    found = []
    for table, width in (("tcp", 8), ("tcp6", 32)):
        for line in Path(f"/proc/net/{table}").read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] == "0A" and fields[9] in inodes:  # LISTEN
                host, port = fields[1].split(":")
                raw = bytes.fromhex(host)  # 32-bit words in host (little-endian) order
                packed = b"".join(raw[i:i + 4][::-1] for i in range(0, width // 2, 4))
                found.append(f"{ipaddress.ip_address(packed)}:{int(port, 16)}")
    return found


def main() -> int:
    executors: list[RayExecutor] = []
    report: dict[str, object] = {}

    def start(spec: EpisodeSpec) -> RayExecutor:
        executors.append(RayExecutor(spec, workers=2, chunk=5))  # a task for each
        return executors[-1]

    def kill(pid: int) -> None:
        report["killed_at"] = time.monotonic()
        os.kill(pid, signal.SIGKILL)

    def on_generation(g: Generation) -> None:
        report[f"generation_{g.index}_at"] = time.monotonic()
        if g.index == 1:
            pids = executors[0].pids()
            report["pids_before"] = pids
            report["sockets"] = listening(_descendants(os.getpid()))
            threading.Timer(0.3, kill, (pids[0],)).start()
        if g.index == RUN["generations"]:
            report["pids_after"] = executors[0].pids()

    result = tune("hexapod", "tripod", executor=start, on_generation=on_generation, **RUN)
    report["history"] = [asdict(g) for g in result.history]
    print(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
