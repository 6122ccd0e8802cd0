"""The live view of a running suite: cells done / running / failed, elapsed and remaining.

The estimate of the time left is the suite's own (remaining episodes × the seconds per
episode measured on this robot so far, or the suite's ``episode_s`` hint, over the workers),
not ``rich``'s (which would extrapolate from cells of very different lengths). Until a cell
of this run has finished there is nothing to go on (the first episodes of cells started
together on a loaded machine extrapolate to tens of hours), and the line says so instead
of printing a number.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, TaskID, TextColumn, TimeElapsedColumn
from rich.progress import Progress as RichProgress

from benchmarks.backends import Job
from benchmarks.store import Key
from rpcl.progress import NO_ESTIMATE, format_duration


def _episodes_done(run_dir: Path) -> int:
    path = run_dir / "curve.csv"
    try:
        with path.open("rb") as fh:
            return max(0, sum(1 for _ in fh) - 1)
    except OSError:
        return 0


class Progress:
    """Live view of a suite: cells done / running / failed, elapsed and remaining time.

    On a terminal, ``rich.progress`` bars on stderr: the suite's cells (with the counts and
    the estimated time left) and each running cell's episodes. Otherwise plain lines (one per
    started and finished cell, and a summary every ``every_s`` seconds).
    """

    DEMO_COST_S = 5.0

    def __init__(
        self,
        jobs: list[Job],
        workers: int,
        skipped: int = 0,
        every_s: float = 60.0,
        hints: dict[str, float] | None = None,
    ):
        self.jobs = jobs
        self.hints = dict(hints or {})  # robot -> seconds per episode (the suite's episode_s)
        self.workers = max(1, workers)
        self.skipped = skipped
        self.every_s = every_s
        self.start = time.time()
        self.running: dict[Key, tuple[Job, float, int]] = {}  # job, started, episodes at start
        self.started_keys: set[Key] = set()
        self.done = 0
        self.failed = 0
        self.rates: dict[str, list[float]] = {}  # robot -> seconds per episode
        self._last_line = 0.0
        self._bars: RichProgress | None = None
        self._suite_bar: TaskID | None = None
        self._cell_bars: dict[Key, TaskID] = {}
        self.tty = sys.stderr.isatty()
        if self.tty:
            self._bars = RichProgress(
                TextColumn("{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                TextColumn("{task.fields[note]}"),
                console=Console(stderr=True),
                refresh_per_second=2,
            )
            self._suite_bar = self._bars.add_task("cells", total=len(jobs), note="")
            self._bars.start()

    # -- events --------------------------------------------------------------------------
    def started(self, job: Job) -> None:
        self.running[job.key] = (job, time.time(), _episodes_done(job.run_dir))
        self.started_keys.add(job.key)
        if self._bars is not None:  # a training cell counts episodes, an evaluation one step
            total = job.cell.episodes if job.cell.kind == "train" and job.cell.episodes else 1
            self._cell_bars[job.key] = self._bars.add_task(
                f"  {escape(job.cell.label)}", total=total, note="" if total > 1 else "eval"
            )
        if not self.tty:
            self._print(f"start  {job.cell.label}" + ("  (re-run alone)" if job.suspect else ""))
        self.tick()

    def finished(self, job: Job, result: dict[str, Any]) -> None:
        _, t0, ep0 = self.running.pop(job.key, (job, time.time(), 0))
        if self._bars is not None and job.key in self._cell_bars:
            self._bars.remove_task(self._cell_bars.pop(job.key))
        ok = result.get("status") == "done"
        self.done += ok
        self.failed += not ok
        if ok and job.cell.kind == "train" and job.cell.episodes:
            ran = max(1, job.cell.episodes - ep0)
            self.rates.setdefault(job.cell.robot, []).append((time.time() - t0) / ran)
        if not self.tty:
            what = "done  " if ok else "FAILED"
            extra = ""
            if ok:
                ev = (result.get("evaluations") or [{}])[0]
                mean = (ev.get("summary") or {}).get("score_mean")
                extra = f"  score {mean:.1f}" if mean is not None else ""
            else:
                err = (result.get("error") or "").strip().splitlines()
                extra = f"  {err[-1] if err else ''}"
            self._print(f"{what} {job.cell.label}  {format_duration(time.time() - t0)}{extra}")
        self.tick()

    def tick(self) -> None:
        if self._bars is not None:
            self._update_bars()
        elif time.time() - self._last_line > self.every_s:
            self._print(self.summary_line())

    def close(self) -> None:
        if self._bars is not None:
            self._update_bars()
            self._bars.stop()
            self._bars = None
        print(self.summary_line(), file=sys.stderr, flush=True)

    # -- estimates -----------------------------------------------------------------------
    def _rate(self, robot: str) -> float | None:
        if self.rates.get(robot):
            return sum(self.rates[robot]) / len(self.rates[robot])
        observed = []
        for job, t0, ep0 in self.running.values():
            if job.cell.robot == robot:
                n = _episodes_done(job.run_dir) - ep0
                if n >= 5:
                    observed.append((time.time() - t0) / n)
        if observed:
            return sum(observed) / len(observed)
        if robot in self.hints:  # the suite's estimate for this robot
            return self.hints[robot]
        # No cell of this robot yet: any robot's rate (finished cells, then running ones).
        every = [r for rs in self.rates.values() for r in rs]
        if not every:
            for job, t0, ep0 in self.running.values():
                n = _episodes_done(job.run_dir) - ep0
                if job.cell.kind == "train" and n >= 5:
                    every.append((time.time() - t0) / n)
        return sum(every) / len(every) if every else None

    def remaining_s(self) -> float | None:
        """Estimated wall time left: remaining episodes x seconds per episode / workers;
        ``None`` (not known) until a cell of this run has finished."""
        if self.done == 0:
            return None
        pending = [j for j in self.jobs if j.key not in self.started_keys]
        work = 0.0
        for job in pending:
            if job.cell.kind != "train":
                work += self.DEMO_COST_S
                continue
            rate = self._rate(job.cell.robot)
            if rate is None:
                return None
            work += rate * max(0, (job.cell.episodes or 0) - _episodes_done(job.run_dir))
        for job, t0, _ in self.running.values():
            if job.cell.kind != "train":
                work += max(0.0, self.DEMO_COST_S - (time.time() - t0))
                continue
            rate = self._rate(job.cell.robot)
            if rate is None:
                return None
            work += rate * max(0, (job.cell.episodes or 0) - _episodes_done(job.run_dir))
        return work / self.workers

    def summary_line(self) -> str:
        total = len(self.jobs)
        return (
            f"[rpcl bench] {self.done + self.failed}/{total} cells finished "
            f"({self.done} done, {self.failed} failed, {len(self.running)} running"
            + (f", {self.skipped} already stored" if self.skipped else "")
            + f"); elapsed {format_duration(time.time() - self.start)}, "
            f"remaining {self._estimate()}"
        )

    def _estimate(self) -> str:
        left = self.remaining_s()
        if left is None:
            return f"{NO_ESTIMATE} (no cell finished)" if self.done == 0 else NO_ESTIMATE
        return f"~{format_duration(left)}"

    def _print(self, line: str) -> None:
        self._last_line = time.time()
        stamp = time.strftime("%H:%M:%S")
        print(f"{stamp} {line}", file=sys.stderr, flush=True)

    def _update_bars(self) -> None:
        """The suite's bar (cells finished, the counts and the estimate beside it) and one
        bar per running cell (its episodes so far, from its ``curve.csv``)."""
        assert self._bars is not None and self._suite_bar is not None
        note = (
            f"{self.done} done, {self.failed} failed, {len(self.running)} running"
            + (f", {self.skipped} already stored" if self.skipped else "")
            + f"; remaining {self._estimate()}"
        )
        self._bars.update(self._suite_bar, completed=self.done + self.failed, note=note)
        for key, bar in self._cell_bars.items():
            job = self.running[key][0]
            if job.cell.kind == "train" and job.cell.episodes:
                self._bars.update(bar, completed=_episodes_done(job.run_dir))
