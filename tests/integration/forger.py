"""A hostile process on the LCM group: answers samples with forged results before the
controller can (used by test_e2e_hardening.py).

    python tests/integration/forger.py [--evil-id evil] [--wrong-attempt] [--status-only] [--echo-token]

Default: for each sample on WAM_SAMPLE_<id> it publishes an OK, returned, reward-1 result
from controller "evil" and, with --wrong-attempt, the same from the right controller id
with attempt + 1000 (a forger who knows the id but not the attempt).

--status-only: it never reads a sample, only WAM_STATUS and WAM_RESULT (what the issue's
forger did): it learns the session from the results it sees and, for every sample a
heartbeat shows in flight, answers from that controller with attempts 0..3 and, for every
result it sees, with the next attempt; it cannot know the sample's token (it sends zeros
and a random one).

--echo-token: for each sample, also the result a forger who reads everything can make:
the right controller, attempt and token, once without an authentication trailer and once
with a made-up one (it has no lab key).

Prints "ready" once subscribed and the number of forged results on SIGTERM.
"""

from __future__ import annotations

import argparse
import os
import signal
import struct
import sys
import time

import lcm
import wamlcm
from wamlcm import channels


def forged(session: str, iteration: int, sample_index: int, sample_id: int, attempt: int, cid: str,
           token: list[int]) -> bytes:
    m = wamlcm.rollout_result_t()
    m.utime = int(time.time() * 1e6)
    m.session, m.iteration, m.sample_index, m.sample_id = session, iteration, sample_index, sample_id
    m.attempt, m.controller_id, m.status, m.reason = attempt, cid, m.STATUS_OK, ""
    m.token = token
    m.hit = m.cleared_net = m.landed_in = m.returned = True
    m.landing_x, m.landing_y, m.net_clearance, m.min_racket_distance, m.reward = 4.0, 0.0, 0.5, 0.0, 1.0
    m.safety_events, m.max_tracking_error, m.sim_time, m.wall_time = 0, 0.0, 1.0, 0.1
    return m.encode()


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--evil-id", default="evil")
    ap.add_argument("--wrong-attempt", action="store_true")
    ap.add_argument("--status-only", action="store_true")
    ap.add_argument("--echo-token", action="store_true")
    a = ap.parse_args()
    lc = lcm.LCM()
    count = 0
    stop = False
    session = ""
    answered: set[tuple[str, int, int]] = set()

    def send(data: bytes) -> None:
        nonlocal count
        lc.publish(channels.RESULT, data)
        count += 1

    def guesses(cid: str, sid: int, attempts: range) -> None:
        for att in attempts:
            if not session or (cid, sid, att) in answered:
                continue
            answered.add((cid, sid, att))
            for token in ([0] * 16, list(struct.unpack("16b", os.urandom(16)))):
                send(forged(session, 0, 0, sid, att, cid, token))

    def on_status(_ch: str, data: bytes) -> None:
        try:
            st = wamlcm.controller_status_t.decode(data)
        except Exception:
            return
        if st.busy and st.current_sample_id >= 0:
            guesses(st.controller_id, int(st.current_sample_id), range(4))

    def on_result(_ch: str, data: bytes) -> None:
        nonlocal session
        try:
            r = wamlcm.rollout_result_t.decode(data)
        except Exception:
            return
        if r.controller_id == a.evil_id:
            return
        session = r.session
        if (r.controller_id, int(r.sample_id), int(r.attempt)) in answered:
            return  # its own (or one it answered already): no chain reaction
        guesses(r.controller_id, int(r.sample_id), range(r.attempt + 1, r.attempt + 2))
        guesses(r.controller_id, int(r.sample_id) + 1, range(2))  # the next sample, before it is sent

    def on_sample(channel: str, data: bytes) -> None:
        s = wamlcm.policy_sample_t.decode(data)  # a sealed sample decodes too (the trailer is ignored)
        target = channel[len(channels.SAMPLE_PREFIX):]
        ids = (s.session, s.iteration, s.sample_index, s.sample_id)
        send(forged(*ids, s.attempt, a.evil_id, list(s.token)))
        if a.wrong_attempt:
            send(forged(*ids, s.attempt + 1000, target, list(s.token)))
        if a.echo_token:
            real = forged(*ids, s.attempt, target, list(s.token))
            send(real)
            send(real + b"WAM\x01" + struct.pack(">q", int(time.time() * 1e6)) + os.urandom(32))

    def on_term(*_: object) -> None:
        nonlocal stop
        stop = True

    signal.signal(signal.SIGTERM, on_term)
    if a.status_only:
        lc.subscribe(channels.STATUS, on_status)
        lc.subscribe(channels.RESULT, on_result)
    else:
        lc.subscribe(channels.SAMPLE_PREFIX + ".*", on_sample)
    print("ready", flush=True)
    while not stop:
        try:
            lc.handle_timeout(100)
        except OSError:  # EINTR when SIGTERM arrives
            pass
    print(count, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
