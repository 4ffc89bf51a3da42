"""Ray, started once per process: embedded and local unless an address names a cluster.

Shared by ``massprops sweep``, ``massprops evaluate --ray`` and the RLlib trainer. Nothing
here imports Ray at module level: ``massprops train`` and ``import massprops_env`` load no Ray.
"""

from __future__ import annotations

import os
import socket

LOCAL = "local"


def resolve_address(address: str | None) -> str | None:
    """The cluster to join: ``address``, else ``RAY_ADDRESS``, else None (start local Ray)."""
    address = address or os.environ.get("RAY_ADDRESS") or None
    return None if address == LOCAL else address


def connect(address: str | None = None, num_cpus: int | None = None) -> None:
    """Start local Ray (``num_cpus`` if given, else every core), or join the cluster at
    ``address``; a ValueError naming the address if no cluster answers there. A second call
    in the same process reuses the running Ray."""
    import ray

    address = resolve_address(address)
    if address is not None:
        _check_reachable(address)
    if ray.is_initialized():
        return
    # Trials and tasks pin their own torch/numba threads; Ray should not add OMP threads.
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:
        if address is None:
            ray.init(  # "local": a new Ray of its own, even if another one runs here
                address="local",
                num_cpus=num_cpus,
                include_dashboard=False,
                log_to_driver=False,
                configure_logging=False,
            )
        else:
            ray.init(address=address, log_to_driver=False, configure_logging=False)
    except (ConnectionError, RuntimeError, ValueError) as error:
        message = str(error).strip().splitlines()[0] if str(error).strip() else type(error)
        raise ValueError(
            f"Ray address {address!r}: no Ray cluster answers there ({message})"
        ) from None


def _check_reachable(address: str, timeout: float = 3.0) -> None:
    """Fail fast on a host:port nothing listens on (ray.init would retry for minutes)."""
    if address == "auto":  # ray.init itself fails at once when no local cluster runs
        return
    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        raise ValueError(f"Ray address {address!r}: expected HOST:PORT, ray://HOST:PORT or auto")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except OSError as error:
        raise ValueError(
            f"Ray address {address!r}: no Ray cluster answers there ({error}); start one with "
            "'ray start --head' or leave the address out to run locally"
        ) from None


def cluster_cpus() -> int:
    """CPUs of the Ray cluster this process is connected to."""
    import ray

    return int(ray.cluster_resources().get("CPU", 1))
