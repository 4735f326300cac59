"""Ray for a sweep: a new instance on this machine (local only, no usage statistics) or a
cluster joined at an address, within a time limit (learner.sweep.cluster.head runs the trials on it)."""

from __future__ import annotations

import os
import signal
import socket
import sys
import threading
import time
from typing import Any, NoReturn

__all__ = ["ray_init", "use_own_sigterm", "ConnectError", "probe", "CONNECT_TIMEOUT_S"]

CONNECT_TIMEOUT_S = 30.0
INTERRUPT_GRACE_S = 60.0  # an interrupt waits this long for ray.init to end

# Ray on this machine must not reach out: no usage statistics, and the "usage disabled" notice
# and cloud-metadata probes its head process still makes go to a closed local port instead
# (HTTP(S)_PROXY; NO_PROXY keeps Ray's own gRPC on 127.0.0.1 direct).
_RAY_ENV = {
    "RAY_USAGE_STATS_ENABLED": "0", "RAY_BACKEND_LOG_LEVEL": "error",
    "RAY_USAGE_STATS_REPORT_URL": "http://127.0.0.1:9/",
}
# Read when Ray is imported, so set before that (`use_own_sigterm`). Without it Ray's C++ core
# takes SIGTERM from the sweep's own handler once it connects: it prints a stack, and its
# watchdog aborts the process 3 s later, or the process hangs in recv.
RAY_IMPORT_ENV = {"RAY_DISABLE_FAILURE_SIGNAL_HANDLER": "1"}


def use_own_sigterm() -> None:
    """SIGTERM stays this process's (the sweep's interrupt), never Ray core's crash handler."""
    os.environ.update(RAY_IMPORT_ENV)
    constants = sys.modules.get("ray._private.ray_constants")
    if constants is not None and hasattr(constants, "RAY_DISABLE_FAILURE_SIGNAL_HANDLER"):
        constants.RAY_DISABLE_FAILURE_SIGNAL_HANDLER = True  # Ray imported before this call


_RAY_LOCAL_ENV = {  # for the instance this process starts only (a cluster's address must stay reachable)
    "HTTP_PROXY": "http://127.0.0.1:9", "HTTPS_PROXY": "http://127.0.0.1:9",
    "http_proxy": "http://127.0.0.1:9", "https_proxy": "http://127.0.0.1:9",
    "NO_PROXY": "127.0.0.1,localhost,::1", "no_proxy": "127.0.0.1,localhost,::1",
}


class ConnectError(RuntimeError):
    """No Ray cluster could be joined; `hard` when ray.init itself hung (the process must go)."""

    def __init__(self, message: str, hard: bool = False) -> None:
        super().__init__(message)
        self.hard = hard


def _cluster_target(address: str) -> tuple[str, int] | None:
    """HOST, PORT that `address` leads to (ray://HOST:PORT, HOST:PORT, or auto: RAY_ADDRESS,
    else what the last `ray start` on this machine recorded); None for auto with neither."""
    if address == "auto":
        address = os.environ.get("RAY_ADDRESS", "")
        if not address:
            from ray._private.services import find_bootstrap_address

            address = find_bootstrap_address(None) or ""
        if not address:
            return None
    a = address.removeprefix("ray://")
    host, _, port = a.rpartition(":")
    if not host or not port.isdigit():
        raise ConnectError(f"--address {address}: not HOST:PORT, ray://HOST:PORT or auto")
    return host.strip("[]"), int(port)


def probe(host: str, port: int, timeout: float) -> str | None:
    """None if something accepts a TCP connection at host:port within `timeout`, else why not."""
    end = time.monotonic() + timeout
    why = "no answer"
    while time.monotonic() < end:
        try:
            with socket.create_connection((host, port), timeout=max(0.5, min(5.0, end - time.monotonic()))):
                return None
        except OSError as exc:
            why = exc.strerror or type(exc).__name__
            time.sleep(0.5)
    return why


def ray_init(address: str | None, num_cpus: int | None, connect_timeout_s: float = CONNECT_TIMEOUT_S) -> Any:
    """ray.init on this machine (a new instance: 127.0.0.1 only, no dashboard, no usage
    statistics; never a cluster registered here) or joined to the cluster at `address`
    (ray://HOST:PORT, HOST:PORT or auto), within `connect_timeout_s`."""
    os.environ.update(_RAY_ENV)
    use_own_sigterm()
    try:
        import ray
    except ImportError:
        raise RuntimeError("Ray is not installed: pip install '.[sweep]' (or run the grid with --local)") from None
    if not address:
        # "local": a new instance even where `ray start` registered a cluster or RAY_ADDRESS is
        # set. Ray's own "cluster off" switch makes it take 127.0.0.1 as this node's address
        # instead of asking the route to a public resolver which address it is.
        os.environ.pop("RAY_ADDRESS", None)
        os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
        os.environ.update(_RAY_LOCAL_ENV)
        _init_here(ray, dict(address="local", num_cpus=num_cpus or os.cpu_count() or 1, include_dashboard=False,
                             _node_ip_address="127.0.0.1", log_to_driver=False, configure_logging=False))
        return ray
    target = _cluster_target(address)
    if target is None:
        raise ConnectError("--address auto: no Ray cluster is registered on this machine (no `ray start` here "
                           "and RAY_ADDRESS unset); give the head's HOST:PORT")
    why = probe(*target, timeout=connect_timeout_s)
    if why is not None:
        raise ConnectError(f"--address {address}: no Ray head answers at {target[0]}:{target[1]} within "
                           f"{connect_timeout_s:g} s ({why}); is it up and reachable from here?")
    limit_s = connect_timeout_s + 15.0
    done = _init_in_thread(ray, limit_s, dict(address=address, log_to_driver=False, configure_logging=False))
    if "ok" not in done and "error" not in done:
        raise ConnectError(f"--address {address}: {target[0]}:{target[1]} answers but Ray did not connect within "
                           f"{limit_s:g} s (see the sweep's log)", hard=True)
    if "error" in done:
        first = (str(done["error"]).strip().splitlines() or [type(done["error"]).__name__])[0]
        raise ConnectError(f"--address {address}: could not join the Ray cluster: {type(done['error']).__name__}: "
                           f"{first[:300]}")
    return ray


def _shut_down_and_interrupt(ray: Any, started: bool) -> NoReturn:
    """The end of an interrupted start or join: Ray shut down if it `started`, then the
    interrupt goes on (KeyboardInterrupt)."""
    if started:
        try:
            ray.shutdown()
        except Exception:  # noqa: BLE001 - nothing more to end
            pass
    raise KeyboardInterrupt


def _init_here(ray: Any, kwargs: dict[str, Any]) -> None:
    """ray.init(**kwargs) for a new instance, in this thread (the instance's processes end with
    the thread that started them), never interrupted halfway: an interrupt half-way leaves
    Ray's C++ core half made, and the process then crashes or hangs on its way out. SIGTERM
    and Ctrl-C while it starts are held (ray.init's own SIGTERM handler, sys.exit, is kept
    out); once it has started, Ray is shut down and the interrupt goes on (KeyboardInterrupt)."""
    if threading.current_thread() is not threading.main_thread():
        ray.init(**kwargs)  # no signals to hold: they reach the main thread only
        return
    held: list[int] = []
    ray_utils = sys.modules.get("ray._private.utils")
    own_setter = getattr(ray_utils, "set_sigterm_handler", None)
    before = {sig: signal.signal(sig, lambda signum, frame: held.append(signum))
              for sig in (signal.SIGTERM, signal.SIGINT)}
    if own_setter is not None:
        ray_utils.set_sigterm_handler = lambda handler: None  # type: ignore[union-attr]
    try:
        ray.init(**kwargs)
    finally:
        if own_setter is not None:
            ray_utils.set_sigterm_handler = own_setter  # type: ignore[union-attr]
        for sig, handler in before.items():
            signal.signal(sig, handler)
    if held:
        _shut_down_and_interrupt(ray, started=True)


def _init_in_thread(ray: Any, limit_s: float, kwargs: dict[str, Any]) -> dict[str, Any]:
    """ray.init(**kwargs), joining a cluster (it starts no processes here), in a thread of its
    own; {"ok": True}, {"error": exc}, or {} where it still runs after `limit_s`.

    As in `_init_here`, the join is never interrupted halfway. In a thread of its own ray.init
    sets no SIGTERM handler, so this process's stays; an interrupt (SIGTERM or Ctrl-C, in the
    main thread) waits for the join to end, shuts Ray down, and then goes on (KeyboardInterrupt)."""
    done: dict[str, Any] = {}

    def init() -> None:
        try:
            ray.init(**kwargs)
            done["ok"] = True
        except BaseException as exc:  # Ray Client raises anything from grpc up
            done["error"] = exc

    th = threading.Thread(target=init, name="ray-init", daemon=True)
    th.start()
    end = time.monotonic() + limit_s
    interrupted = False
    while th.is_alive() and time.monotonic() < end:
        try:
            th.join(0.2)
        except KeyboardInterrupt:
            if not interrupted:  # from now on at most the grace period
                interrupted = True
                end = min(end, time.monotonic() + INTERRUPT_GRACE_S)
    if interrupted:
        if th.is_alive():
            raise ConnectError(f"interrupted while joining the Ray cluster, and the join had not ended "
                               f"{INTERRUPT_GRACE_S:g} s later (see the sweep's log); nothing of the sweep ran",
                               hard=True)
        _shut_down_and_interrupt(ray, started="ok" in done)
    return done
