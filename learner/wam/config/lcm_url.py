"""`--lcm-url`: a URL LCM can open, checked before anything starts (learner train, play,
observe, reactivate)."""

from __future__ import annotations

import re

from learner.wam.config.usage import UsageError

__all__ = ["check_lcm_url"]


def check_lcm_url(url: str | None) -> None:
    """--lcm-url: a URL LCM can open (on udpm, with its multicast route present)."""
    if not url:
        return
    # The provider's form first (LCM itself prints a line of its own for a URL it cannot parse).
    if len(url) > 1024 or not re.fullmatch(r"(udpm|mpudpm|memq|file|tcpq)://[^\s]*", url):
        raise UsageError(f"--lcm-url {url[:80]}: not an LCM provider URL (udpm://GROUP:PORT?ttl=N, memq://, "
                         "file://PATH, tcpq://HOST:PORT)")
    import lcm

    try:
        lcm.LCM(url)
    except (RuntimeError, OSError) as exc:
        raise UsageError(f"--lcm-url {url}: LCM cannot open it ({exc}; a provider such as "
                         "udpm://239.255.76.67:7667?ttl=1, and a multicast route on the interface)") from None

