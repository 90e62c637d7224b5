"""Connect to Ray the one way every COLMAR command does.

- `address` given (or `RAY_ADDRESS` set, as inside `ray job submit`): join that cluster.
- Otherwise start a private Ray for this process, bound to 127.0.0.1, with `num_cpus`.
Every session uses the `colmar` namespace, where the named evaluation service lives.
"""

from __future__ import annotations

import os
import socket

NAMESPACE = "colmar"


def joins_cluster(address: str | None) -> bool:
    """Whether `connect(address)` joins an existing cluster rather than starting a private Ray."""
    return bool(address or os.environ.get("RAY_ADDRESS"))  # `ray job submit` sets RAY_ADDRESS


def connect(address: str | None = None, num_cpus: float = 1, log_to_driver: bool = True) -> bool:
    """Initialise Ray unless it already is; True when this call started a private local Ray."""
    import ray

    if ray.is_initialized():
        return False
    if joins_cluster(address):
        ray.init(address=address, namespace=NAMESPACE, log_to_driver=log_to_driver)
        return False
    os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")  # bind 127.0.0.1 only
    # address="local": a new private Ray even when `ray start` made a cluster on this machine.
    ray.init(address="local", num_cpus=max(1, int(num_cpus + 0.999)), include_dashboard=False, namespace=NAMESPACE,
             log_to_driver=log_to_driver)
    return True


def connection_error(address: str, timeout_s: float = 5.0) -> Exception | None:
    """None when something accepts a TCP connection at a Ray address (HOST:PORT, or ray://HOST:PORT) within
    `timeout_s`, else why not (an OSError, or a ValueError for a port that is not a number)."""
    host, _, port = address.removeprefix("ray://").rpartition(":")
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except (OSError, ValueError) as error:
        return error
    return None
