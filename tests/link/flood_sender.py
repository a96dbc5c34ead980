"""Flood one robot with ``speed`` commands from a separate interpreter (test helper).

Usage: ``python flood_sender.py ENDPOINT ROBOT RATE_HZ SECONDS``. Prints one JSON object:
queries sent, ACKs, error replies by reason, queries with no or several replies.
"""

from __future__ import annotations

import json
import sys
import time
from collections import Counter

import zenoh

from firmware_host.link import OperatorConfig
from firmware_host.link.encoding import JSON

BATCH = 10


def main() -> None:
    endpoint, robot = sys.argv[1], sys.argv[2]
    rate, seconds = float(sys.argv[3]), float(sys.argv[4])
    session = zenoh.open(OperatorConfig.from_cli([endpoint], None).zenoh_config())
    try:
        pending = []
        start = time.monotonic()
        for batch in range(int(rate * seconds / BATCH)):
            delay = start + batch * BATCH / rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            for i in range(BATCH):
                payload = json.dumps({"speed": 0.1 + ((batch * BATCH + i) % 190) / 100})
                pending.append(session.get(f"gaitd/{robot}/cmd/speed", payload=payload,
                                           encoding=JSON, timeout=10))
        sent_s = time.monotonic() - start
        acks, errors, wrong_count = 0, Counter[str](), 0
        for handler in pending:
            replies = list(handler)
            if len(replies) != 1:
                wrong_count += 1
                continue
            error = replies[0].err
            if error is None:
                acks += 1
            else:
                errors[json.loads(error.payload.to_bytes())["error"]] += 1
        print(json.dumps({"sent": len(pending), "sent_s": sent_s, "acks": acks,
                          "errors": dict(errors), "not_one_reply": wrong_count,
                          "elapsed_s": time.monotonic() - start}))
    finally:
        session.close()


if __name__ == "__main__":
    main()
