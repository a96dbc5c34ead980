"""Reading a ``gaitd servo sim`` process that a test started (the ``sim_process`` fixture)."""

from __future__ import annotations

import json
import signal
import subprocess
from typing import Any


def stopped_counters(proc: subprocess.Popen[str]) -> list[dict[str, Any]]:
    """Stop the simulator; its per-bus counters (collisions, replies_sent, …)."""
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=10)
    counters: list[dict[str, Any]] = json.loads(out.splitlines()[-1])["stopped"]
    return counters
