"""Performance figures of the harness, each against a limit measured in the same run.

::

    python -m benchmarks.perf [--out DIR] [--quick] [--only eval,training,...]
    rpcl bench --preset perf [--out DIR]

On a shared machine absolute timings move with the load, so every figure is reported with
a *limit* measured back to back in the same process (or the same run), and their ratio:

* **evaluation** — :func:`benchmarks.eval_throughput.measure` (the paired evaluation of a
  demonstrator on the fixed set of 1000 initial states x up to 1000 steps, policy
  included) against raw batched ``mj_step`` on the same replicated model;
* **training** — a cart-pole RPCL run (``train_run('cartpole', method='rpcl',
  demonstrator='lqr-paper')``): environment steps per second against raw single-copy
  ``mj_step`` (``frame_skip`` substeps per control step), and where the time goes (a
  cProfile of a second, identical run, summarised by function group);
* **throughput** — the training-throughput targets: RPCL training on the crazyflie
  (``pi``, the paper's 279 episodes) and the walker (``gait``, 2000 episodes at K = 200; 30
  at K = 20 in quick mode), every control step (the learner's and the demonstrator's) per
  CPU second against raw one-copy ``mj_step``, the paper budgets' time, and a 1000-state MountainCar
  evaluation of a learned policy against gymnasium's own environments;
* **hot path** — the per-step cost of acting, ``Task.step`` and observing, each as a
  multiple of one raw ``mj_step`` control period;
* **control** — drone MPC solve times (:func:`benchmarks.mpc_timing.mpc_timing`) and the
  walker gait's ``act()`` time, against their control periods;
* **suite scaling** — equal cells through the runner's local pool (1 and 2 workers) and
  Ray, with speed-up and per-cell backend overhead;
* **memory** — peak resident memory of a training run and of a suite worker (child
  processes), and the inventory's no-copy sampling.

Figures are written to ``perf.json`` and ``perf.md`` in ``--out`` and printed as a table
(figure, value, limit/reference, ratio, target, met?). Not a test: numbers depend on the
machine; ``tests/benchmarks/test_perf_smoke.py`` only checks that the functions run.

Modules: ``common`` (targets, clock, table row, the raw simulator limit), one module per
section (``evaluation``, ``training``, ``throughput``, ``hot_path`` with the control
timings, ``scaling`` with the memory figures), ``table`` (rows, text and Markdown) and
``run`` (:func:`run_perf`, the command line).
"""

from benchmarks.perf.common import SECTIONS
from benchmarks.perf.evaluation import eval_figures
from benchmarks.perf.hot_path import control_figures, hot_path_figures, walker_act_timing
from benchmarks.perf.run import main, run_perf
from benchmarks.perf.scaling import inventory_check, memory_figures, suite_scaling
from benchmarks.perf.table import build_rows, format_table
from benchmarks.perf.throughput import mountaincar_eval_figures, throughput_figures
from benchmarks.perf.training import training_figures

__all__ = [
    "SECTIONS",
    "build_rows",
    "control_figures",
    "eval_figures",
    "format_table",
    "hot_path_figures",
    "inventory_check",
    "main",
    "memory_figures",
    "mountaincar_eval_figures",
    "run_perf",
    "suite_scaling",
    "throughput_figures",
    "training_figures",
    "walker_act_timing",
]
