"""Batches on a Dask ``distributed`` scheduler, safe on a cluster shared with other batches.

- The address is checked before anything else (``tcp://HOST:PORT``; a dashboard's ``http://``
  address is refused with a hint); connecting gives up after :data:`CONNECT_TIMEOUT_S`, and a
  scheduler without workers after ``worker_wait_s``: an exit-2 message either way, nothing run.
- Every worker must run the client's combistab (version and the digest of the derive, engines
  and scenarios sources, :func:`~._scenario.code_identity`): checked on every worker before
  anything is submitted, and again inside each task (for workers that join later). A mismatch
  stops the batch with both values named: before any work nothing is stored; found by a task
  of a worker that joined later, the runs already stored (each by a worker whose task checked
  it runs this code) are kept, and the message says how many.
- A task carries everything its run reads (the vehicle file's text, checked against its digest
  on the worker), and its key comes from that content plus the batch's identity:
  ``combistab-<run_id>-<token>``. Two batches with the same run ids on one scheduler never share
  a result unless their runs are the same computation for the same folder.
- Each future is released as soon as its result is stored, so a worker lost later does not make
  the scheduler recompute results that are already on disk.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import re
from collections.abc import Callable
from typing import Any

from ._problems import InvalidInputError
from ._run_execution import RunOutcome, execute_run
from ._scenario import code_identity

CONNECT_TIMEOUT_S = 10.0
"""How long connecting to a scheduler may take before the address is reported unreachable [s]."""

WORKER_WAIT_S = 60.0
"""Default wait for a scheduler's first worker [s] (``--worker-wait``)."""

_ADDRESS = re.compile(
    r"^(?:(?P<scheme>[a-z][a-z0-9+.-]*)://)?(?P<host>\[[0-9a-fA-F:.]+\]|[^\s/:\[\]]+):(?P<port>\d+)$"
)
SCHEMES = ("tcp", "tls", "ws", "wss")


class WorkerMismatchError(Exception):
    """Raised in a task on a worker whose combistab differs from the client's."""


def scheduler_address(text: str) -> str:
    """``text`` as a scheduler address (``tcp://`` added to ``HOST:PORT``); a clear error if not."""
    match = _ADDRESS.match(text.strip())
    scheme = match and match["scheme"]
    if match is None or (scheme is not None and scheme not in SCHEMES):
        hint = (
            " (that is a web address, e.g. the dashboard's; the scheduler itself listens on "
            "tcp://HOST:8786 by default)"
            if text.strip().lower().startswith(("http://", "https://"))
            else ""
        )
        raise InvalidInputError(
            f"--scheduler {text!r}: not a Dask scheduler address; give tcp://HOST:PORT{hint}"
        )
    if not 1 <= int(match["port"]) <= 65535:
        raise InvalidInputError(f"--scheduler {text!r}: port {match['port']} is not in 1..65535")
    return f"{scheme or 'tcp'}://{match['host']}:{int(match['port'])}"


def _differences(theirs: Any, ours: dict[str, str]) -> str | None:
    """How a worker's identity differs from the client's (None if it does not)."""
    if not isinstance(theirs, dict):
        return f"it reports no combistab identity ({theirs!r})"
    names = {"version": "combistab version", "code_digest": "derive/engines/scenarios source digest"}
    lines = [
        f"{names[key]} {theirs.get(key)!s} on the worker, {ours[key]} on this client"
        for key in names
        if theirs.get(key) != ours[key]
    ]
    return "; ".join(lines) or None


def _refusal(worker: str, difference: str, *, stored: int = 0) -> InvalidInputError:
    """The error for a worker running other code; ``stored``: runs of this batch already stored
    (by workers that run this code: each task checks its worker first)."""
    if stored:
        kept = (
            f"the batch stopped; the {stored} run{'s' if stored > 1 else ''} already stored came "
            "from workers running this code and are kept, running the batch again resumes"
        )
    else:
        kept = "nothing was stored for this batch"
    return InvalidInputError(
        f"--scheduler: worker {worker} runs other code than this client: {difference}. Install "
        f"the same combistab on every worker ({kept})"
    )


async def _identity(address: str) -> Any:
    from distributed.comm import connect as open_comm

    comm = await open_comm(address, timeout=CONNECT_TIMEOUT_S)
    try:
        await comm.write({"op": "identity", "reply": True})
        return await comm.read()
    finally:
        comm.abort()


def _probe(address: str) -> None:
    """Ask ``address`` who it is, within :data:`CONNECT_TIMEOUT_S`: a Dask scheduler must answer.

    Done on a private event loop in its own thread before a ``Client`` exists (a ``Client``
    that fails to start lingers and blocks for another 20 s when collected).
    """
    with concurrent.futures.ThreadPoolExecutor(1) as thread:
        future = thread.submit(asyncio.run, asyncio.wait_for(_identity(address), CONNECT_TIMEOUT_S))
        try:
            reply = future.result()
        except (OSError, TimeoutError) as error:
            raise InvalidInputError(
                f"--scheduler {address}: no Dask scheduler answered within {CONNECT_TIMEOUT_S:g} s "
                f"({type(error).__name__}: {error})"
            ) from None
        except Exception as error:  # noqa: BLE001 - whatever answered, it does not speak Dask
            raise InvalidInputError(
                f"--scheduler {address}: what answered there is not a Dask scheduler "
                f"({type(error).__name__}: {str(error)[:200]})"
            ) from None
    if not (isinstance(reply, dict) and reply.get("type") == "Scheduler"):
        raise InvalidInputError(
            f"--scheduler {address}: what answered there is not a Dask scheduler (it says {str(reply)[:200]})"
        )


def connect(address: str, *, worker_wait_s: float = WORKER_WAIT_S):
    """A ``distributed.Client`` on ``address`` with at least one worker, every worker checked
    to run this combistab; an :class:`InvalidInputError` (exit 2) saying what is wrong if not."""
    from distributed import Client

    address = scheduler_address(address)
    _probe(address)
    client = Client(address, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
    try:
        try:
            client.wait_for_workers(1, timeout=worker_wait_s)
        except TimeoutError:
            raise InvalidInputError(
                f"--scheduler {address}: the scheduler has no workers (waited {worker_wait_s:g} s, "
                f"see --worker-wait); start some with `dask worker {address}`; nothing was run"
            ) from None
        ours = code_identity()
        try:
            identities = client.run(code_identity)
        except Exception as error:  # noqa: BLE001 - a worker that cannot even import combistab
            raise InvalidInputError(
                f"--scheduler {address}: a worker cannot run combistab ({type(error).__name__}: "
                f"{error}); install the same combistab on every worker"
            ) from None
        for worker, theirs in sorted(identities.items()):
            difference = _differences(theirs, ours)
            if difference is not None:
                raise _refusal(worker, difference)
    except BaseException:
        client.close()
        raise
    return client


def checked_run(spec: dict[str, Any]) -> RunOutcome:
    """:func:`execute_run`, on a worker that runs the client's code (raises if it does not)."""
    client = {"version": spec["version"], "code_digest": spec["code_digest"]}
    difference = _differences(code_identity(), client)
    if difference is not None:
        from distributed import get_worker

        try:
            where = get_worker().address
        except ValueError:  # not in a Dask worker (called directly)
            where = "(this process)"
        raise WorkerMismatchError(where, difference)
    return execute_run(spec)


def task_key(spec: dict[str, Any], batch: str) -> str:
    """A readable key unique to the run's content (vehicle text included) and its batch."""
    from dask.base import tokenize

    return f"combistab-{spec['run_id']}-{tokenize(spec, batch)}"


def run_on_dask(client, specs: list[dict], batch: str, store: Callable[[RunOutcome], None]) -> None:
    """Run every spec on the client's cluster, calling ``store`` with each outcome as it comes;
    ``batch`` (e.g. the output folder) keeps two batches' keys apart."""
    from distributed import as_completed

    futures = client.map(checked_run, specs, pure=False, key=[task_key(s, batch) for s in specs])
    spec_of = {future.key: spec for future, spec in zip(futures, specs, strict=True)}
    pending = as_completed(futures, loop=client.loop)
    del futures  # from here on only `pending` holds the futures, until each is stored
    stored = 0
    for future in pending:
        spec = spec_of.pop(future.key)
        try:
            outcome = future.result()
        except WorkerMismatchError as error:
            client.cancel(list(pending.futures))
            raise _refusal(*error.args, stored=stored) from None
        except Exception as error:  # noqa: BLE001 - a lost worker or connection fails its run only
            document = {"error": f"the worker running it failed: {type(error).__name__}: {error}"}
            outcome = RunOutcome(spec["run_id"], "failed", document)
        store(outcome)
        stored += 1
        future.release()  # stored: the scheduler may forget it (never recomputed on a worker loss)
