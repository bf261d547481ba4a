"""Which Ray runs the job: an embedded local one (no ``--address``) or an existing cluster.

- no ``--address``: ``ray.init(address="local", num_cpus=N)`` in this process, N = ``--num-cpus`` or this
  machine's CPUs; it ends with the job. (A Ray this process already initialised, e.g. by a library user or
  a test, is used as it is and left running.)
- ``--address auto``: the cluster Ray finds on this machine (``RAY_ADDRESS``, the last ``ray start``, or a
  running head);
- ``--address HOST:PORT`` (the head's GCS port, 6379 by default) or ``ray://HOST:PORT`` (Ray Client, 10001).

Before any work, :func:`check_address` resolves the address and opens a TCP connection to it with a short
timeout, so an unreachable cluster is one line and exit code 2 instead of Ray's minute of retries.
"""

from __future__ import annotations

import logging
import os
import re
import socket

from gsdit.errors import InputError

__all__ = ["check_address", "start_ray", "cluster_resources", "CONNECT_TIMEOUT_S"]

log = logging.getLogger(__name__)

CONNECT_TIMEOUT_S = 3.0


def _host_port(address: str, flag: str) -> tuple[str, int]:
    m = re.fullmatch(r"(?:ray://)?\[?([^\]\s/]+?)\]?:(\d{1,5})", address)
    if m is None or not 0 < int(m.group(2)) < 65536:
        raise InputError(f"{flag} must be auto, HOST:PORT or ray://HOST:PORT, got {address!r}")
    return m.group(1), int(m.group(2))


def _reachable(host: str, port: int, timeout: float) -> str | None:
    """None when a TCP connection to host:port opens within ``timeout`` s, else why not."""
    try:
        with socket.create_connection((host, port), timeout=timeout):
            return None
    except TimeoutError:
        return f"no answer within {timeout:g} s"
    except OSError as e:
        return e.strerror or type(e).__name__


def check_address(
    address: str | None, timeout: float = CONNECT_TIMEOUT_S, flag: str = "--address"
) -> str | None:
    """``address`` checked and resolved (``auto`` → HOST:PORT of the cluster found); None for the embedded
    Ray. An InputError when it is malformed, when ``auto`` finds no cluster, or when nothing answers."""
    if address is None:
        return None
    address = address.strip()
    if address == "auto":
        try:
            from ray._private.services import canonicalize_bootstrap_address
        except ImportError:  # a Ray without this helper: let ray.init find it
            return address
        try:
            found = canonicalize_bootstrap_address("auto")
        except (ConnectionError, ValueError) as e:
            reason = str(e).splitlines()[0] if str(e) else type(e).__name__
            raise InputError(
                f"{flag} auto: no running Ray cluster found ({reason.rstrip('.')}); start one with "
                "`ray start --head`, or leave out --address to use an embedded Ray"
            ) from None
        if found is None:
            raise InputError(
                f"{flag} auto: no running Ray cluster found; leave out --address for an embedded Ray"
            )
        host, port = _host_port(found, flag)
        why = _reachable(host, port, timeout)
        if why is not None:
            raise InputError(f"{flag} auto: the Ray cluster at {found} does not answer ({why})")
        return found
    host, port = _host_port(address, flag)
    why = _reachable(host, port, timeout)
    if why is not None:
        raise InputError(f"{flag} {address}: cannot reach a Ray cluster there ({why})")
    return address


def start_ray(address: str | None, num_cpus: int | None = None, verbose: bool = False) -> tuple[bool, str]:
    """Initialise Ray for the job; returns (whether this call started it, i.e. shuts it down; what it is)."""
    import ray

    if ray.is_initialized():
        return False, "the Ray already running in this process"
    quiet = {"log_to_driver": verbose, "logging_level": logging.INFO if verbose else logging.WARNING}
    if address is None:
        n = int(num_cpus or os.cpu_count() or 1)
        ray.init(address="local", num_cpus=n, include_dashboard=False, **quiet)
        return True, f"embedded local Ray ({n} CPUs)"
    try:
        ray.init(address=address, **quiet)
    except (ConnectionError, RuntimeError, ValueError) as e:
        reason = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise InputError(f"--address {address}: cannot connect to Ray ({reason})") from None
    return True, f"Ray cluster at {address}"


def cluster_resources() -> dict[str, float]:
    """CPUs and GPUs of the connected cluster (0 when absent)."""
    import ray

    r = ray.cluster_resources()
    return {"CPU": float(r.get("CPU", 0)), "GPU": float(r.get("GPU", 0))}
