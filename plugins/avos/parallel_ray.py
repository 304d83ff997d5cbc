"""The Ray backend of :func:`avos.parallel.run_units`: each unit is a Ray task, placed on a node with its resources.

Imported only for ``executor="ray"``, so the local pool needs nothing new; without the ``ray`` package the first
call says in one line how to install it. Units are idempotent and written atomically, so a unit whose worker
died (killed, node lost) simply runs again; a unit that raises is not retried, and its own exception reaches
the caller (not Ray's wrapper). Ctrl-C, or a caller that stops reading, cancels every unit not finished.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from avos import AvosError

INSTALL = '--executor ray needs the ray package: pip install -e ".[ray]" (or pip install "ray>=2.9").'
RETRIES = 3  # runs of a unit whose worker process died, after the first
SEND_S = 0.2  # a unit sends its progress at most this often (one message per batch of callbacks)
POLL_S = 0.2  # how often the driver collects the progress sent
log = logging.getLogger("avos.parallel")  # one line per unit: the node it ran on


def import_ray():
    """The ``ray`` module, or an :class:`AvosError` saying how to install it."""
    try:
        import ray
    except ImportError:
        raise AvosError(INSTALL) from None
    return ray


def connect(address: str | None = None):
    """Connect this process to Ray (once) and return the ``ray`` module.

    Parameters
    ----------
    address
        The cluster (``HOST:PORT`` of its head); None takes ``RAY_ADDRESS``, else starts a local Ray for this
        process (stopped when it exits). A process already connected keeps its connection.
    """
    ray = import_ray()
    if ray.is_initialized():
        return ray
    address = address or os.environ.get("RAY_ADDRESS")
    try:
        if address:
            ray.init(address=address, logging_level=logging.WARNING)
        else:
            ray.init(address="local", include_dashboard=False, logging_level=logging.WARNING)
    except ConnectionError as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise AvosError(f"--ray-address {address}: no Ray cluster there ({first}); start one with "
                        "`ray start --head` or leave --ray-address and RAY_ADDRESS unset.") from None  # fmt: skip
    return ray


def require_node(ray, cpus: float, gpus: float, asked_by: str) -> None:
    """Refuse units that no live node of the cluster could ever hold (Ray would wait for one forever)."""
    nodes = [n["Resources"] for n in ray.nodes() if n["Alive"]]
    if not any(r.get("CPU", 0) >= cpus and r.get("GPU", 0) >= gpus for r in nodes):
        have = ", ".join(f"{r.get('CPU', 0):g} CPU + {r.get('GPU', 0):g} GPU" for r in nodes) or "no live node"
        raise AvosError(f"{asked_by}: one unit needs {cpus:g} CPU + {gpus:g} GPU, but no Ray node has them "
                        f"({have}); add such a node or ask for less.")  # fmt: skip


def _run_unit(folder: str, fn: Callable, *args: Any) -> tuple[str, Any]:
    """A Ray task: ``fn(*args)`` in the command's ``folder`` (where the node has it), its progress delivered
    before it returns, and the node it ran on."""
    import ray

    if os.path.isdir(folder):  # relative paths mean what they meant to the command (on shared storage)
        os.chdir(folder)
    result = fn(*args)
    for arg in args:
        if isinstance(arg, RayReporter):
            arg.flush()
    context = ray.get_runtime_context()
    return f"{context.get_node_id()[:8]} ({ray.util.get_node_ip_address()})", result


def run_on_ray(
    fn: Callable, units: list[tuple], address: str | None, cpus: float, gpus: float
) -> Iterator[tuple[int, Any]]:
    """:func:`avos.parallel.run_units` on Ray: yield ``(index, result)`` as each unit finishes."""
    if not units:  # e.g. a resumed make-world with every scan done: no Ray to start
        return
    ray = connect(address)
    require_node(ray, cpus, gpus, "--executor ray")
    task = ray.remote(_run_unit).options(num_cpus=cpus, num_gpus=gpus, max_retries=RETRIES, retry_exceptions=False)
    index = {task.remote(os.getcwd(), fn, *unit): i for i, unit in enumerate(units)}
    pending = list(index)
    try:
        while pending:
            [ready], pending = ray.wait(pending, num_returns=1)
            try:
                node, result = ray.get(ready)
            except ray.exceptions.RayTaskError as error:  # the unit raised: its own exception, not Ray's wrapper
                raise error.cause from None
            log.info("unit %d/%d ran on node %s", index[ready] + 1, len(units), node)
            yield index[ready], result
    finally:  # an error, Ctrl-C or a caller that stopped reading: end the rest now, as the local pool does
        for ref in pending:
            ray.cancel(ref, force=True)


class RayReporter:
    """One unit's progress callback on Ray: ``reporter(*args)`` sends ``(key, *args)`` to the driver's mailbox,
    in batches (one actor call per :data:`SEND_S`, not per callback)."""

    def __init__(self, mailbox, key: Any):
        self.mailbox, self.key = mailbox, key
        self.items: list[tuple] = []
        self.sent = 0.0

    def __getstate__(self) -> dict:
        return {"mailbox": self.mailbox, "key": self.key, "items": [], "sent": 0.0}

    def __call__(self, *args: Any) -> None:
        self.items.append((self.key, *args))
        if time.monotonic() - self.sent >= SEND_S:
            self.mailbox.put.remote(self.items)  # calls from one process reach the actor in order
            self.items, self.sent = [], time.monotonic()

    def flush(self) -> None:
        """Send what is left and wait until the mailbox has it (the unit's end)."""
        import ray

        ray.get(self.mailbox.put.remote(self.items))
        self.items = []


class _Mailbox:
    """The actor that holds the progress the units sent until the driver takes it."""

    def __init__(self):
        self.items: list[tuple] = []

    def put(self, items: list[tuple]) -> None:
        self.items.extend(items)

    def take(self) -> list[tuple]:
        items, self.items = self.items, []
        return items


@contextmanager
def ray_progress_channel(on_progress: Callable[..., None], address: str | None) -> Iterator[Callable[[Any], Any]]:
    """:func:`avos.parallel.progress_channel` on Ray: a mailbox actor, and a thread that relays what it holds."""
    ray = connect(address)
    mailbox = ray.remote(num_cpus=0)(_Mailbox).remote()
    stop = threading.Event()

    def relay() -> None:
        while True:
            stopping = stop.wait(POLL_S)
            for item in ray.get(mailbox.take.remote()):
                on_progress(*item)
            if stopping:  # the units are done: what they sent is in the mailbox, and was just relayed
                return

    thread = threading.Thread(target=relay, daemon=True)
    thread.start()
    try:
        yield lambda key: RayReporter(mailbox, key)
    finally:
        stop.set()
        thread.join()
        ray.kill(mailbox)
