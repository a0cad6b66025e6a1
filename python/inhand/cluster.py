"""inhand's own trainer on a Ray cluster: ``inhand train`` with its rollouts collected by Ray
actors on any number of machines.

Each worker is a Ray actor hosting the Rust vector env and a Rust copy of the learner
(:class:`inhand._native.ClusterWorker`); it collects with the code ``inhand train`` collects
with. The learner runs in this process: the project's PPO update (Rust), the curricula, the
metrics, checkpoints and learning curve of ``inhand train``'s run directory. So ``inhand eval``,
``render --policy``, ``--init-from`` and ``--resume`` work on a cluster run unchanged, a cluster
run resumes locally and the reverse, and with one worker a run is ``inhand train``'s bit for bit.

    python -m inhand.train --ray-address auto --workers 8 --envs-per-worker 32 \\
        --task up@egad:200 --backend mujoco --out runs/up-egad

or from Python::

    import inhand.cluster
    inhand.cluster.train(["--task", "pendulum", "--out", "runs/p"], workers=2, envs_per_worker=8)

Needs Ray (``pip install 'inhand[ray]'``). Faults: a worker that dies or loses its node is
replaced (up to ``max_restarts`` times per slot) or, when no node can host it, dropped; its
rollout of that update is missing, nothing is counted twice. A rollout with a NaN is refused
and counted in ``cluster.json`` next to ``metrics.csv``.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

try:
    import ray
    import ray.exceptions
except ImportError as e:  # pragma: no cover - depends on the environment
    raise ImportError("inhand.cluster needs Ray: pip install 'inhand[ray]'") from e

from . import _native

__all__ = ["RayDriver", "connect", "distill", "train"]

#: Faults a test can inject: ``{"round": N, "worker": K, "kind": "exit" | "nan"}`` hits
#: worker ``K`` (its first incarnation) at the driver's ``N``-th broadcast (1-based).
Fault = dict


def _log(message: str) -> None:
    print(f"inhand.cluster: {message}", file=sys.stderr, flush=True)


@ray.remote
class RolloutActor:
    """A Ray actor holding one :class:`inhand._native.ClusterWorker`."""

    def __init__(self, spec_json: str, faults: Sequence[Fault] = ()):
        self._spec = json.loads(spec_json)
        self._faults = [f for f in faults if f["worker"] == self._spec["worker"]]
        # The env (and, with `threads = 0`, the learner copy) steps on the CPUs Ray gave it.
        cpus = ray.get_runtime_context().get_assigned_resources().get("CPU", 1.0)
        self._worker = _native.ClusterWorker(spec_json, threads=max(1, int(cpus)))

    def hello(self) -> tuple[str, str, str]:
        """The worker's handshake, its node and its package version."""
        node = ray.get_runtime_context().get_node_id()
        return self._worker.hello(), node, _native.__version__

    def collect(self, broadcast: bytes, round_index: int) -> bytes:
        """One rollout on the learner's broadcast."""
        if self._spec["restarts"] == 0:
            for fault in self._faults:
                if fault["round"] == round_index:
                    if fault["kind"] == "exit":
                        os._exit(1)  # dies mid-rollout, as a crashed process does
                    if fault["kind"] == "nan":
                        self._worker.poison_next_report()
        return self._worker.collect(broadcast)

    def run_state(self) -> bytes:
        """The env's run state and the acting state of its episodes (one-worker checkpoints)."""
        return self._worker.run_state()


@dataclass
class _Slot:
    spec: dict[str, Any]
    actor: Any = None
    node: str = ""

    @property
    def worker(self) -> int:
        return int(self.spec["worker"])


@dataclass
class RayDriver:
    """The transport the Rust learner calls (``start``, ``collect``, ``run_state``): starts the
    workers as Ray actors spread over the nodes, sends every broadcast to all of them through
    the object store (one copy per node), replaces workers that fail.

    ``cpus_per_worker`` CPUs are reserved for each actor (its env's threads should match:
    ``--set task.threads=…`` for the hand tasks). ``max_restarts`` replacements per worker slot;
    a replacement that no node can host within ``replace_timeout_s`` is dropped and the run goes
    on with the others. ``on_round(round, driver)`` runs before each broadcast (tests remove
    nodes there)."""

    cpus_per_worker: float = 1.0
    max_restarts: int = 3
    start_timeout_s: float = 300.0
    replace_timeout_s: float = 60.0
    faults: Sequence[Fault] = ()
    on_round: Callable[[int, "RayDriver"], None] | None = None
    rounds: int = 0
    slots: list[_Slot] = field(default_factory=list)
    events: list[str] = field(default_factory=list)

    def _spawn(self, slot: _Slot) -> Any:
        return RolloutActor.options(
            num_cpus=self.cpus_per_worker, scheduling_strategy="SPREAD", max_restarts=0
        ).remote(json.dumps(slot.spec), list(self.faults))

    def _hello(self, slot: _Slot, timeout_s: float) -> str:
        hello, slot.node, version = ray.get(slot.actor.hello.remote(), timeout=timeout_s)
        if version != _native.__version__:
            raise RuntimeError(
                f"worker {slot.worker} on node {slot.node} runs inhand {version}, the learner "
                f"{_native.__version__}: install the same version on every node"
            )
        return hello

    def start(self, specs: list[str]) -> list[str]:
        """Starts one actor per worker spec (JSON) and returns their handshakes."""
        cpus = ray.cluster_resources().get("CPU", 0.0)
        need = len(specs) * self.cpus_per_worker
        if need > cpus:
            raise ValueError(
                f"{len(specs)} workers × {self.cpus_per_worker:g} CPUs need {need:g} CPUs; the "
                f"Ray cluster has {cpus:g}: lower --workers or --cpus-per-worker, or add nodes"
            )
        self.slots = [_Slot(json.loads(s)) for s in specs]
        for slot in self.slots:
            slot.actor = self._spawn(slot)
        try:
            hellos = [self._hello(slot, self.start_timeout_s) for slot in self.slots]
        except ray.exceptions.GetTimeoutError as e:
            raise RuntimeError(
                f"the workers did not start within {self.start_timeout_s:g} s (is every node "
                "up, with the same inhand installed?)"
            ) from e
        except ray.exceptions.RayError as e:
            raise RuntimeError(f"a worker failed to start: {_short(e)}") from e
        nodes = sorted({s.node[:8] for s in self.slots})
        _log(f"{len(self.slots)} workers on {len(nodes)} nodes ({', '.join(nodes)})")
        return hellos

    def collect(self, broadcast: bytes) -> list[Any]:
        """Sends ``broadcast`` to every live worker; their reports (``bytes``) in worker order,
        ``(worker, reason)`` for each one that failed (it is replaced or dropped)."""
        self.rounds += 1
        if self.on_round is not None:
            self.on_round(self.rounds, self)
        ref = ray.put(broadcast)
        live = [s for s in self.slots if s.actor is not None]
        pending = [(slot, slot.actor.collect.remote(ref, self.rounds)) for slot in live]
        replies: list[Any] = []
        for slot, future in pending:
            try:
                replies.append(ray.get(future))
            except ray.exceptions.RayError as e:
                reason = f"{type(e).__name__}: {_short(e)}"
                replies.append((slot.worker, reason))
                self._event(f"worker {slot.worker} failed at round {self.rounds} ({reason})")
                self._replace(slot)
        return replies

    def _replace(self, slot: _Slot) -> None:
        try:
            ray.kill(slot.actor, no_restart=True)
        except Exception:  # noqa: BLE001 - already gone
            pass
        slot.actor = None
        if slot.spec["restarts"] >= self.max_restarts:
            self._event(f"worker {slot.worker} failed {self.max_restarts + 1} times: dropped")
            return
        slot.spec["restarts"] += 1
        slot.spec["config"]["seed"] = _native.worker_seed(
            slot.spec["run_seed"], slot.worker, slot.spec["restarts"]
        )
        slot.actor = self._spawn(slot)
        try:
            self._hello(slot, self.replace_timeout_s)
            self._event(f"worker {slot.worker} replaced on node {slot.node[:8]}")
        except (ray.exceptions.GetTimeoutError, ray.exceptions.RayError, RuntimeError) as e:
            ray.kill(slot.actor, no_restart=True)
            slot.actor = None
            live = sum(s.actor is not None for s in self.slots)
            self._event(
                f"no node could host worker {slot.worker} again ({type(e).__name__}); the run "
                f"goes on with {live} workers"
            )

    def _event(self, message: str) -> None:
        self.events.append(message)
        _log(message)

    def run_state(self) -> bytes:
        """Worker 0's run state (one-worker runs' checkpoints)."""
        slot = self.slots[0]
        if slot.actor is None:
            raise RuntimeError("worker 0 is gone: its run state cannot be saved")
        return ray.get(slot.actor.run_state.remote())

    def live_workers(self) -> int:
        """Workers that are up."""
        return sum(s.actor is not None for s in self.slots)

    def shutdown(self) -> None:
        """Ends every worker actor."""
        for slot in self.slots:
            if slot.actor is not None:
                ray.kill(slot.actor, no_restart=True)
                slot.actor = None


def _short(error: BaseException, limit: int = 300) -> str:
    text = " ".join(str(error).split())
    return text if len(text) <= limit else text[:limit] + "…"


def connect(address: str | None, timeout_s: float = 10.0, **init_kwargs: Any) -> None:
    """Connects this process to the Ray cluster at ``address`` (``host:port`` of its head,
    ``auto`` for the one ``ray start`` left on this machine, ``None`` to start a local one).
    An address where nothing answers is a ``ConnectionError`` naming it, in ``timeout_s``."""
    if ray.is_initialized():
        return
    if address not in (None, "auto", "local") and not address.startswith("ray://"):
        host, _, port = address.rpartition(":")
        if not host or not port.isdigit():
            raise ValueError(f"--ray-address {address!r} is not HOST:PORT (or `auto`)")
        try:
            socket.create_connection((host, int(port)), timeout=timeout_s).close()
        except OSError as e:
            raise ConnectionError(
                f"no Ray cluster answers at {address} ({e}): start its head with "
                f"`ray start --head --port={port}` and the others with `ray start "
                f"--address={address}`, or pass --ray-address of a running one"
            ) from e
    init_kwargs.setdefault("log_to_driver", False)
    init_kwargs.setdefault("configure_logging", False)
    try:
        ray.init(address=address, **init_kwargs)
    except ConnectionError as e:
        raise ConnectionError(f"cannot join the Ray cluster at {address}: {e}") from e


def train(
    args: Sequence[str],
    *,
    workers: int,
    envs_per_worker: int,
    address: str | None = None,
    driver: RayDriver | None = None,
    **driver_kwargs: Any,
) -> RayDriver:
    """Runs ``inhand train ARGS`` (its options exactly: ``--task``, ``--preset``, ``--config``,
    ``--set``, ``--out``, ``--resume``, …) with ``workers`` Ray workers of ``envs_per_worker``
    environments each; ``num_envs`` of the run is their product. SIGTERM and SIGINT stop it
    after the update in progress, with its final checkpoint (as ``inhand train``). Returns the
    driver (its ``events`` list what failed)."""
    return _run(_native.train_cluster, args, workers, envs_per_worker, address, driver,
                driver_kwargs)


def distill(
    args: Sequence[str],
    *,
    workers: int,
    envs_per_worker: int,
    address: str | None = None,
    driver: RayDriver | None = None,
    **driver_kwargs: Any,
) -> RayDriver:
    """:func:`train` for ``inhand distill ARGS``: a DAgger student of the reduced state (or the
    teacher's own space) from ``--teacher``, which every node loads from the same path (the
    same checkout, or a shared file system). A vision student (`--set student.space="points"`)
    trains the same way: its workers render the cameras and send their voxel clouds."""
    return _run(_native.distill_cluster, args, workers, envs_per_worker, address, driver,
                driver_kwargs)


def _run(native: Callable[..., None], args: Sequence[str], workers: int, envs_per_worker: int,
         address: str | None, driver: RayDriver | None, driver_kwargs: dict) -> RayDriver:
    if workers < 1 or envs_per_worker < 1:
        raise ValueError(
            f"--workers {workers} and --envs-per-worker {envs_per_worker} must be at least 1"
        )
    connect(address)
    driver = driver or RayDriver(**driver_kwargs)
    previous = {}

    def stop(signum: int, _frame: Any) -> None:
        _log("stopping after the update in progress (a second signal exits at once)")
        _native.request_stop()
        signal.signal(signum, previous.get(signum, signal.SIG_DFL))

    for signum in (signal.SIGTERM, signal.SIGINT):
        try:
            previous[signum] = signal.signal(signum, stop)
        except ValueError:  # not the main thread: leave signals alone
            pass
    started = time.time()
    try:
        native(list(args), driver, workers, envs_per_worker)
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        driver.shutdown()
    _log(f"done in {time.time() - started:.1f} s; {len(driver.events)} fault events")
    return driver
