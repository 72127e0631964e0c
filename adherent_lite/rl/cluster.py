"""Connecting to Ray, the optional dependency of the cluster rollout backend (thesis §4.2.2).

The thesis trained its push-recovery policy with RLlib on Ray with 32 rollout workers. Our trainer
runs the same PPO on one machine with gymnasium vector envs, or, through
:mod:`adherent_lite.rl.ray_rollout`, with its rollouts on a Ray cluster. Ray is an optional extra
(``pip install 'adherent_lite[cluster]'``) and is imported only here, when a Ray backend is asked for.

Addresses (:func:`check_address`):

* ``"local"`` — start a Ray runtime on this machine (stopped again when the backend closes);
* ``"auto"`` — the running cluster this machine is a node of (``ray start --head`` or ``--address``);
* ``"ray://HOST:PORT"`` — a remote cluster through Ray Client (port 10001 by default on the head);
* ``"HOST:PORT"`` — a cluster's GCS address, from a machine that is one of its nodes.

Network addresses are probed first, within ``timeout`` seconds: a TCP connection, then one gRPC call
of the service that must answer there (the Ray Client server's ``ClusterInfo``, the GCS's
``GetClusterId``), so a typo, a closed port or some other service fails in seconds with a clear
message instead of Ray's own retries (20-30 s). Ray Client needs ``grpcio`` (``ray[client]``, in
the ``[cluster]`` extra). If this process is
already connected to Ray (``ray.init`` called by the user, as the tests do), that runtime is used.

>>> check_address("ray://head.example:10001")
('ray', 'head.example', 10001)
>>> check_address("local")
('local', None, None)
"""

from __future__ import annotations

import os
import re
import socket

INSTALL_HINT = "pip install 'adherent_lite[cluster]'"
"""How to get Ray, named in the error raised when it is missing."""
_PROBES = {"ray": ("Ray Client server", "/ray.rpc.RayletDriver/ClusterInfo"),
           "gcs": ("Ray GCS", "/ray.rpc.NodeInfoGcsService/GetClusterId")}
_NETWORK = re.compile(r"^(ray://)?([A-Za-z0-9._-]+|\[[0-9A-Fa-f:]+\]):(\d{1,5})$")


def require_ray():
    """The ``ray`` module; ImportError naming the ``[cluster]`` extra if it is not installed."""
    try:
        import ray
    except ImportError as err:
        raise ImportError(f"the Ray rollout backend needs Ray, which is not installed: {INSTALL_HINT}") from err
    return ray


def check_address(address) -> tuple[str, str | None, int | None]:
    """``(kind, host, port)`` of a Ray address: kind ``"local"``, ``"auto"``, ``"ray"`` (Ray Client) or ``"gcs"``.

    ValueError for anything else.
    """
    if address in ("local", "auto"):
        return address, None, None
    m = _NETWORK.match(address) if isinstance(address, str) else None
    if m is None or not 0 < int(m.group(3)) < 65536:
        raise ValueError(f"Ray address must be 'local', 'auto', 'ray://HOST:PORT' or 'HOST:PORT'; got {address!r}")
    return ("ray" if m.group(1) else "gcs"), m.group(2).strip("[]"), int(m.group(3))


def connect(address: str, num_cpus: int | None = None, timeout: float = 5.0) -> bool:
    """Connect this process to Ray at ``address`` (see the module notes); False if it was already connected.

    ``num_cpus`` sizes a ``"local"`` runtime (default: this machine's CPU count). Raises ValueError for a
    malformed address, ImportError without Ray, ConnectionError (within about ``timeout`` seconds for
    network addresses) when no cluster answers.
    """
    kind, host, port = check_address(address)
    ray = require_ray()
    if kind in ("ray", "gcs"):
        probe(kind, host, port, timeout)
    if ray.is_initialized():
        return False
    try:
        if kind == "local":
            ray.init(address="local", num_cpus=num_cpus or os.cpu_count(), include_dashboard=False)
        else:
            ray.init(address=address)
    except ConnectionError as err:
        raise ConnectionError(f"could not connect to a Ray cluster at {address!r}: {err} (start one with "
                              "`ray start --head`, or use --ray local for a runtime on this machine)") from err
    return True


def probe(kind: str, host: str, port: int, timeout: float = 5.0) -> None:
    """ConnectionError unless the Ray service of ``kind`` (``"ray"`` or ``"gcs"``) answers at host:port within ``timeout`` s."""
    hint = f"start one with `ray start --head` and check the host and port ({host}:{port})"
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as err:
        raise ConnectionError(f"no Ray cluster answers at {host}:{port} ({err}); {hint}") from err
    try:
        import grpc
    except ImportError as err:
        if kind == "ray":
            raise ImportError(f"Ray Client (ray://) needs grpcio: {INSTALL_HINT}") from err
        return  # the GCS path of ray itself needs no grpcio; Ray's own timeout applies
    service, method = _PROBES[kind]
    with grpc.insecure_channel(f"{host}:{port}") as channel:
        try:
            channel.unary_unary(method)(b"", timeout=timeout)
        except grpc.RpcError as err:  # any answer of the method proves the service; these three do not
            if err.code() in (grpc.StatusCode.UNIMPLEMENTED, grpc.StatusCode.UNAVAILABLE,
                              grpc.StatusCode.DEADLINE_EXCEEDED):
                raise ConnectionError(f"no Ray cluster answers at {host}:{port}: no {service} there "
                                      f"({err.code().name}: {err.details()}); {hint}") from err
