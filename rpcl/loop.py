"""The one training loop of every trainer: Algorithm 1's lines 11-14 around a method's step.

:class:`rpcl.learner.RPCL` (with any policy learner, and its controls) steps one episode
of Algorithm 1, :class:`rpcl.actor_critic.ActorCritic` (GAIL, max-margin) one
actor-critic episode; behaviour cloning and MaxEnt IRL step one epoch or one IRL iteration,
and E (``config.episodes``) counts those.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any


class TrainingLoop:
    """Run :meth:`train_step` until E, the method's stop condition, or the callback says so.

    A subclass sets ``config`` (with ``episodes`` and ``min_episodes``), ``episode`` (steps
    taken, advanced by :meth:`train_step`) and ``stopped_early``, and defines
    :meth:`train_step` and :meth:`summary`; :meth:`should_stop` is never true unless it
    says otherwise.
    """

    config: Any
    episode: int
    stopped_early: bool

    def train_step(self) -> dict[str, Any]:
        """One step (an episode, an epoch, an iteration); returns its log row."""
        raise NotImplementedError

    def summary(self) -> dict[str, Any]:
        """The run's counters."""
        raise NotImplementedError

    def should_stop(self) -> bool:
        """Line 12's stop condition, read after ``min_episodes`` steps (none here); it
        never reads the environment reward."""
        return False

    def train(
        self,
        episodes: int | None = None,
        callback: Callable[[dict[str, Any]], bool | None] | None = None,
    ) -> dict[str, Any]:
        """Run until ``episodes`` (default E) or the stop condition; ``callback`` may stop
        the run by returning ``False``. Returns :meth:`summary` and the wall time."""
        total = self.config.episodes if episodes is None else episodes
        start = time.perf_counter()
        while self.episode < total:  # line 11
            if self.episode > self.config.min_episodes and self.should_stop():  # lines 12-14
                self.stopped_early = True
                break
            stats = self.train_step()
            if callback is not None and callback(stats) is False:
                break
        return {**self.summary(), "wall_time_s": time.perf_counter() - start}
