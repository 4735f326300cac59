"""A hostile process on the LCM group: answers every policy sample it sees with forged
results before the controller can (used by test_e2e_hardening.py).

    python tests/integration/forger.py [--evil-id evil] [--wrong-attempt]

For each sample on WAM_SAMPLE_<id> it publishes an OK, returned, reward-1 result from
controller "evil" and, with --wrong-attempt, the same from the right controller id with
attempt + 1000 (a forger who knows the id but not the attempt). Prints "ready" once
subscribed and the number of forged results on SIGTERM.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time

import lcm
import wamlcm
from wamlcm import channels


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--evil-id", default="evil")
    ap.add_argument("--wrong-attempt", action="store_true")
    a = ap.parse_args()
    lc = lcm.LCM()
    forged = 0
    stop = False

    def on_sample(channel: str, data: bytes) -> None:
        nonlocal forged
        s = wamlcm.policy_sample_t.decode(data)
        target = channel[len(channels.SAMPLE_PREFIX):]
        for cid, attempt in [(a.evil_id, s.attempt)] + ([(target, s.attempt + 1000)] if a.wrong_attempt else []):
            m = wamlcm.rollout_result_t()
            m.utime = int(time.time() * 1e6)
            m.session, m.iteration, m.sample_index, m.sample_id = s.session, s.iteration, s.sample_index, s.sample_id
            m.attempt, m.controller_id, m.status, m.reason = attempt, cid, m.STATUS_OK, ""
            m.hit = m.cleared_net = m.landed_in = m.returned = True
            m.landing_x, m.landing_y, m.net_clearance, m.min_racket_distance, m.reward = 4.0, 0.0, 0.5, 0.0, 1.0
            m.safety_events, m.max_tracking_error, m.sim_time, m.wall_time = 0, 0.0, 1.0, 0.1
            lc.publish(channels.RESULT, m.encode())
            forged += 1

    def on_term(*_: object) -> None:
        nonlocal stop
        stop = True

    signal.signal(signal.SIGTERM, on_term)
    lc.subscribe(channels.SAMPLE_PREFIX + ".*", on_sample)
    print("ready", flush=True)
    while not stop:
        try:
            lc.handle_timeout(100)
        except OSError:  # EINTR when SIGTERM arrives
            pass
    print(forged, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
