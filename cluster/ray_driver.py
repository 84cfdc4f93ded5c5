"""The Ray side of `bench ... --executor ray`: a relay between `bench` and Ray actors.

`bench` starts `python -m cluster.ray_driver --address ADDR --exe BENCH --root ROOT --log-dir DIR`
and speaks the worker protocol to it (one JSON object per line, `harness/src/workers/protocol.rs`):

- bench -> driver: `{"run": {"id": I, "kind": K, "payload": P}}` lines, then `"go"` (end of a
  batch; the driver runs it and answers `"batch_done"` after the last outcome), or `"shutdown"`.
- driver -> bench: `{"ready": {"slots": N, "nodes": M}}` once the actors are up (or
  `{"fatal": {"reason": R}}`), then the workers' own `{"done": ...}` / `{"failed": ...}` replies,
  relayed as they finish, in completion order.

Each slot is a Ray actor (`Host`, one CPU) that runs a `bench worker` subprocess on its node and
passes it the same request lines the local pool sends, so the Rust episode loop and the native
control step run on the cluster exactly as locally. Faults use Ray's own mechanisms: a `bench
worker` that dies takes its actor down with it (`os._exit`); Ray restarts the actor
(`max_restarts=-1`) and retries the unit once on it (`max_task_retries=1`); a unit whose actor
died twice is reported failed with the reason. A slot whose node is lost (its raylet killed, the
machine gone) cannot come back: Ray would keep its actor restarting, waiting for a CPU, and the
unit with it, forever. The relay notices (it polls the actors of units in flight): such a slot
is dropped (its actor killed for good, so a late restart cannot run the unit a second time) and
its unit goes to another slot, not counted as a try. Every unit gets exactly one outcome.
"""

from __future__ import annotations

import argparse
import collections
import ctypes
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import IO

LOOPBACK_HOSTS = ("127.", "localhost", "[::1]")


def is_loopback(address: str) -> bool:
    return address.startswith(LOOPBACK_HOSTS)


# A loopback cluster (tests, one machine) must stay on loopback: Ray replaces 127.0.0.1 by the
# machine's outward IP (found by routing towards a public address) unless
# RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0, which Ray reads at import; `bench` sets it for loopback
# addresses (harness/src/ray.rs), and the driver then names 127.0.0.1 as its own node IP.
import ray  # noqa: E402

PR_SET_PDEATHSIG = 1
# Seconds between looks at the actors of units in flight while none finishes.
POLL_S = 2.0
# An actor not alive for this long is taken as lost even if its node looks alive.
LOST_AFTER_S = 180.0
# Environment that makes a worker behave as the driver's `bench` does (cache, venv, root).
FORWARDED_ENV = ("PYRAMIDBENCH_CACHE", "PYRAMIDBENCH_VENV", "PYRAMIDBENCH_ROOT", "RUST_BACKTRACE")


def _die_with_parent() -> None:
    """In the worker child: SIGKILL when the actor process that started it dies."""
    libc = ctypes.CDLL("libc.so.6", use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)


@ray.remote(num_cpus=1, max_restarts=-1, max_task_retries=1)
class Host:
    """One slot: a `bench worker` process on this actor's node, kept warm across units."""

    def __init__(self, exe: str, root: str, log_dir: str, slot: int, env: dict) -> None:
        self.slot = slot
        log = Path(log_dir)
        log.mkdir(parents=True, exist_ok=True)
        self.log_path = log / f"ray-worker-{slot}.log"
        err = open(self.log_path, "ab")  # noqa: SIM115 (handed to the child, lives as long)
        child_env = dict(os.environ)
        child_env.update(env)
        self.proc = subprocess.Popen(
            [exe, "worker", "--root", root, "--index", str(slot)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=err,
            env=child_env,
            preexec_fn=_die_with_parent,
        )
        line = self._read()
        if line is None or not line.startswith('{"ready"'):
            code = self.proc.wait()
            raise RuntimeError(
                f"worker {slot} failed to start on {ray.util.get_node_ip_address()} "
                f"(exit {code}): {tail(self.log_path)}"
            )
        record = {
            "slot": slot,
            "actor_pid": os.getpid(),
            "worker_pid": self.proc.pid,
            "node": ray.get_runtime_context().get_node_id(),
            "time": time.time(),
        }
        with open(log / "ray-pids.jsonl", "a") as f:
            f.write(json.dumps(record) + "\n")

    def _read(self) -> str | None:
        assert self.proc.stdout is not None
        while True:
            raw = self.proc.stdout.readline()
            if not raw:
                return None
            line = raw.decode().strip()
            if line:
                return line

    def pids(self) -> dict:
        return {
            "actor_pid": os.getpid(),
            "worker_pid": self.proc.pid,
            "node": ray.get_runtime_context().get_node_id(),
        }

    def run(self, request: str) -> str:
        """Sends one request line to the worker and returns its reply line."""
        assert self.proc.stdin is not None
        reply = None
        try:
            self.proc.stdin.write(request.encode() + b"\n")
            self.proc.stdin.flush()
            reply = self._read()
        except OSError:
            reply = None
        if reply is None or reply.startswith('{"ready"'):
            # The worker died mid-unit: end this actor too, so Ray restarts it and retries the
            # unit (max_task_retries). Its last words stay in the worker log.
            self.proc.kill()
            code = self.proc.wait()
            print(
                f"worker {self.slot} died (exit {code}): {tail(self.log_path)}",
                file=sys.stderr,
                flush=True,
            )
            os._exit(1)
        return reply

    def close(self) -> None:
        assert self.proc.stdin is not None
        try:
            self.proc.stdin.write(b'"shutdown"\n')
            self.proc.stdin.close()
        except OSError:
            pass
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def tail(path: Path) -> str:
    """The last meaningful line of a log (its error, usually)."""
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError:
        return "no output"
    for line in reversed(lines):
        line = line.strip()
        if line and "WARNING" not in line:
            return line[:300]
    return "no output"


def actor_state(actor: object) -> str:
    """Ray's state of an actor (ALIVE, RESTARTING, DEAD, ...), from the GCS (no dashboard)."""
    from ray._private.state import state

    try:
        info = state.actor_table(actor._actor_id.hex())  # type: ignore[attr-defined]
    except Exception:  # noqa: BLE001 (an unreadable state is no verdict)
        return "UNKNOWN"
    return str(info.get("State", "UNKNOWN")) if isinstance(info, dict) else "UNKNOWN"


def alive_nodes() -> set[str]:
    return {n["NodeID"] for n in ray.nodes() if n.get("Alive")}


class Relay:
    """Holds the actors and runs batches of request lines on them."""

    def __init__(self, out: IO[str], actors: list, nodes: list[str] | None = None) -> None:
        self.out = out
        self.actors = actors
        # The node each slot's actor runs on (from `Host.pids`), and the slots still usable.
        self.nodes = nodes or [""] * len(actors)
        self.live = set(range(len(actors)))

    def send(self, obj: object) -> None:
        self.out.write((obj if isinstance(obj, str) else json.dumps(obj)) + "\n")
        self.out.flush()

    def lost_slots(self, inflight: dict, down_since: dict) -> list[int]:
        """Slots of units in flight whose actor cannot come back: not alive and its node
        dead, or not alive for LOST_AFTER_S."""
        now = time.monotonic()
        nodes = None
        lost = []
        for slot, _uid in inflight.values():
            state = actor_state(self.actors[slot])
            if state == "ALIVE":
                down_since.pop(slot, None)
                continue
            since = down_since.setdefault(slot, now)
            if nodes is None:
                nodes = alive_nodes()
            if (self.nodes[slot] and self.nodes[slot] not in nodes) or now - since > LOST_AFTER_S:
                lost.append(slot)
        return lost

    def drop_slot(self, slot: int) -> None:
        self.live.discard(slot)
        try:
            ray.kill(self.actors[slot], no_restart=True)
        except Exception:  # noqa: BLE001 (already gone)
            pass
        print(f"slot {slot}: its node is lost; its unit goes to another slot", file=sys.stderr)

    def run_batch(self, batch: list[tuple[int, str]]) -> None:
        queue = collections.deque(batch)
        free = sorted(self.live)
        inflight: dict = {}
        down_since: dict = {}
        answered: set[int] = set()
        while queue or inflight:
            while free and queue:
                slot = free.pop()
                uid, line = queue.popleft()
                inflight[self.actors[slot].run.remote(line)] = (slot, uid)
            if not inflight:
                # Every slot lost with its node: no unit can run any more.
                while queue:
                    uid, _ = queue.popleft()
                    reason = "every Ray actor was lost with its node; no slot left to run it"
                    self.send({"failed": {"id": uid, "reason": reason}})
                break
            ready, _ = ray.wait(list(inflight), num_returns=1, timeout=POLL_S)
            if not ready:
                lines = {uid: line for uid, line in batch}
                for slot in self.lost_slots(inflight, down_since):
                    ref = next(r for r, (s, _) in inflight.items() if s == slot)
                    _, uid = inflight.pop(ref)
                    self.drop_slot(slot)
                    queue.appendleft((uid, lines[uid]))
                continue
            for ref in ready:
                slot, uid = inflight.pop(ref)
                free.append(slot)
                down_since.pop(slot, None)
                if uid in answered:
                    continue
                answered.add(uid)
                try:
                    self.send(ray.get(ref))
                except ray.exceptions.RayError as e:
                    first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
                    reason = f"failed 2 times; last: Ray actor died ({type(e).__name__}: {first})"
                    self.send({"failed": {"id": uid, "reason": reason[:600]}})
        self.send('"batch_done"')


def serve(inp: IO[str], relay: Relay) -> None:
    batch: list[tuple[int, str]] = []
    for raw in inp:
        line = raw.strip()
        if not line:
            continue
        if line == '"go"':
            relay.run_batch(batch)
            batch = []
        elif line == '"shutdown"':
            break
        else:
            msg = json.loads(line)
            batch.append((int(msg["run"]["id"]), line))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cluster.ray_driver")
    ap.add_argument("--address", required=True)
    ap.add_argument("--exe", required=True)
    ap.add_argument("--root", required=True)
    ap.add_argument("--log-dir", required=True)
    ap.add_argument("--workers", type=int, default=0, help="slots (default: the cluster's CPUs)")
    a = ap.parse_args(argv)
    # The protocol keeps the original stdout; anything else printing to fd 1 goes to stderr.
    proto = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    relay = Relay(proto, [])
    try:
        extra = {"_node_ip_address": "127.0.0.1"} if is_loopback(a.address) else {}
        ray.init(address=a.address, log_to_driver=False, include_dashboard=False, **extra)
    except Exception as e:  # noqa: BLE001 (any connection failure is the address's)
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        relay.send({"fatal": {"reason": f"cannot connect to Ray at {a.address}: {first}"}})
        return 1
    nodes = [n for n in ray.nodes() if n.get("Alive")]
    cpus = int(sum(n.get("Resources", {}).get("CPU", 0) for n in nodes))
    slots = min(a.workers, cpus) if a.workers > 0 else cpus
    if slots < 1:
        relay.send({"fatal": {"reason": f"the Ray cluster at {a.address} has no CPU"}})
        return 1
    env = {k: os.environ[k] for k in FORWARDED_ENV if k in os.environ}
    actors = [Host.remote(a.exe, a.root, a.log_dir, i, env) for i in range(slots)]
    try:
        pids = ray.get([h.pids.remote() for h in actors])
    except ray.exceptions.RayError as e:
        lines = [ln for ln in str(e).splitlines() if "failed to start" in ln]
        reason = lines[-1].strip() if lines else str(e).strip().splitlines()[0]
        relay.send({"fatal": {"reason": reason[:600]}})
        return 1
    relay = Relay(proto, actors, [p["node"] for p in pids])
    relay.send({"ready": {"slots": slots, "nodes": len(nodes)}})
    serve(sys.stdin, relay)
    try:
        ray.get([actors[i].close.remote() for i in sorted(relay.live)], timeout=60)
    except ray.exceptions.RayError:
        pass
    ray.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
