"""A Ray cluster on this machine, on loopback only: a head plus N-1 more nodes.

`python -m cluster.local --nodes 2 --cpus-per-node 1` starts it, prints one JSON line
`{"address": "127.0.0.1:PORT", "nodes": N, "raylets": [PID, ...]}` (the head's raylet first; the
fault tests kill another node's) and keeps it up until its standard input closes
(or SIGTERM/SIGINT), then shuts down exactly the processes it started. Tests and
`bench perf eval --executor ray` use it; nothing listens on any address but 127.0.0.1, there is
no dashboard and no usage report.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading

LOOPBACK = "127.0.0.1"


def loopback_env() -> None:
    """Settings every Ray process this module starts inherits."""
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    # Ray replaces a 127.0.0.1 address by the machine's outward IP (found by routing towards a
    # public address) unless this is off; off, its node IP is the loopback one. Read by
    # ray_constants at import, so set before `import ray`.
    os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
    os.environ.setdefault("RAY_DISABLE_DOCKER_CPU_WARNING", "1")


def node_args(cpus: int, temp_dir: str | None) -> dict:
    args = {
        "num_cpus": cpus,
        "node_ip_address": LOOPBACK,
        "include_dashboard": False,
        "object_store_memory": 80 * 1024 * 1024,
    }
    if temp_dir:
        args["temp_dir"] = temp_dir
    return args


def start(nodes: int, cpus_per_node: int, temp_dir: str | None = None):  # noqa: ANN201 (ray.cluster_utils.Cluster)
    """Starts the cluster and waits until every node is alive."""
    loopback_env()
    from ray._private.utils import get_ray_address_file
    from ray.cluster_utils import Cluster

    # Ray's test cluster writes its address to the default temp dir (/tmp/ray) whatever temp_dir
    # the nodes get, and fails if that folder does not exist (a fresh machine, a cleaned /tmp).
    os.makedirs(os.path.dirname(get_ray_address_file(None)), exist_ok=True)

    head = node_args(cpus_per_node, temp_dir)
    head["dashboard_host"] = LOOPBACK
    cluster = Cluster(initialize_head=True, head_node_args=head, shutdown_at_exit=True)
    for _ in range(nodes - 1):
        cluster.add_node(**node_args(cpus_per_node, temp_dir))
    cluster.wait_for_nodes()
    return cluster


def raylet_pids(cluster) -> list[int]:  # noqa: ANN001 (ray.cluster_utils.Cluster)
    """The raylet process of each node, the head's first."""
    from ray._private import ray_constants

    pids = []
    for node in cluster.list_all_nodes():
        procs = node.all_processes.get(ray_constants.PROCESS_TYPE_RAYLET, [])
        pids.extend(p.process.pid for p in procs[:1])
    return pids


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cluster.local")
    ap.add_argument("--nodes", type=int, default=2)
    ap.add_argument("--cpus-per-node", type=int, default=1)
    ap.add_argument("--temp-dir", default=None, help="Ray's session files (default /tmp/ray)")
    a = ap.parse_args(argv)
    if a.nodes < 1 or a.cpus_per_node < 1:
        print("cluster.local: --nodes and --cpus-per-node must be at least 1", file=sys.stderr)
        return 2
    cluster = start(a.nodes, a.cpus_per_node, a.temp_dir)
    done = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: done.set())

    def wait_stdin() -> None:
        sys.stdin.read()
        done.set()

    threading.Thread(target=wait_stdin, daemon=True).start()
    line = {"address": cluster.address, "nodes": a.nodes, "raylets": raylet_pids(cluster)}
    print(json.dumps(line), flush=True)
    done.wait()
    cluster.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
