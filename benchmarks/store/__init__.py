"""The result store: one SQLite file (stdlib ``sqlite3``) per suite output folder.

Keys are ``(robot, method, variant, seed, hash)`` where ``hash`` covers the cell's
configuration and the package source (:meth:`benchmarks.suite.Cell.config_hash`). A cell is
written in one transaction, and only once its result is complete: its row in ``cells`` and
its evaluations (per-initial-state scores) appear together or not at all, so a suite killed
at any moment (SIGINT, SIGKILL, power cut) never leaves a half-written cell, and a restart
skips exactly the cells whose rows are there.

Tables
------
``cells``
    One row per finished cell: status ``done`` or ``failed`` (with the traceback, and in
    ``failure_json`` what kind of failure the worker found: ``{"kind": "diverged",
    "reason": "at episode N: ..."}`` or ``{"kind": "crashed"}``), the cell's definition,
    the training summary, timing and the worker that ran it.
``evaluations``
    Per cell, one row per evaluated checkpoint (``which``: ``final``, the checkpoint at the
    end of training or a demonstrator's run; ``early-stop``, in a training cell of a suite
    with ``early_stop = true``, the snapshot or final checkpoint chosen on validation
    states, with the choice in its summary: the rule, the chosen episode and every
    candidate's validation score): per-initial-state scores, lengths and success flags as
    JSON arrays, in the order of the task's fixed evaluation set.
``snapshots``
    Per training cell, one row per policy snapshot the trainer left in
    ``<run dir>/snapshots/episode-NNNNNN.pt`` (``rpcl.train.train_run`` keeps 10, evenly
    spaced), evaluated on the same fixed states as the final policy: the training episode,
    the mean / std / median score, the success rate and the per-state scores (JSON). They
    are diagnostics of stability across training (final vs best policy), never used for
    training or for choosing a policy.
``sessions``
    One row per ``rpcl bench`` invocation: command, suite text, machine, wall time. Status
    ``running`` until it ends (``complete``, ``complete-with-failures``, ``interrupted``);
    ``finished_at`` and the counts are updated after every stored result, so a session
    killed mid-run keeps the time it worked, and the next session marks it ``killed``.

Faults
------
Opening checks the file (SQLite's header, ``PRAGMA quick_check``, the store's tables and
schema version) and every record (:mod:`benchmarks.store.checks`): a zero-length, damaged
or foreign file, or a record of the wrong shape, is refused with a :class:`StoreError` that
names it and how to recover, and is never written to (``rpcl bench`` checks before its
first write). A new store is created atomically (written beside, then renamed) and an older
one is upgraded in one transaction; a write that fails for a cause outside the file (a full
disk, a read-only place) is a :class:`StoreWriteError` (an ``OSError``: exit 1), rolled
back. Readers
(``rpcl bench check``, the report) open it read-only and never change it. ``rpcl bench``
holds :func:`lock_results_dir` on the results directory while it runs, so a second one on
the same ``--out`` refuses, naming the process that holds it.

Schema versions: 1 had no ``snapshots`` table; opening a version-1 store adds it (empty),
so older results stay readable and simply have no snapshot scores. The nullable column
``cells.failure_json`` came later within version 2: opening an older store for writing adds
it, a reader that does not know it ignores it, and a failed row without it (written before
it existed) is read as before: its training diverged when its traceback says so
(:func:`divergence`). The ``early-stop`` evaluations are rows of ``evaluations`` under a
``which`` of their own, no change of schema: a store written before them has none (its
cells simply have no early-stopped result), and a reader that knows only ``final`` never
looks at them.
"""

from benchmarks.store.database import SCHEMA_VERSION, STORE_NAME, ResultStore
from benchmarks.store.files import PID_NAME, StoreError, StoreWriteError, lock_results_dir
from benchmarks.store.records import (
    DIVERGED_MARK,
    EARLY_STOP,
    FINAL,
    CellRecord,
    Evaluation,
    Key,
    Snapshot,
    divergence,
)

__all__ = [
    "DIVERGED_MARK",
    "EARLY_STOP",
    "FINAL",
    "PID_NAME",
    "SCHEMA_VERSION",
    "STORE_NAME",
    "CellRecord",
    "Evaluation",
    "Key",
    "ResultStore",
    "Snapshot",
    "StoreError",
    "StoreWriteError",
    "divergence",
    "lock_results_dir",
]
