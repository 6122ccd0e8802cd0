"""Benchmark suites as data: a TOML file expands into cells (robot, method, variant, seed).

A suite file (``benchmarks/presets/<name>.toml``, or any path) reads::

    name = "quick"
    description = "..."
    seeds = [0, 1]            # every learning cell runs once per seed
    eval_states = 1000        # the first N states of each task's fixed evaluation set
    checkpoint_every_s = 30   # how often training cells save a resumable checkpoint
    early_stop = false        # true: learner cells also report their policy early-stopped
                              # on validation states (beside the final one; see below)

    [variants]                # named hyper-parameter override sets (rpcl --set)
    default = {}
    "gamma-0.9" = { gammas = [0.9] }
    paper-literal = { paper_literal = true }    # expands to rpcl.config.PAPER_LITERAL

    [[group]]                 # methods x variants, crossed with every robot and seed
    methods = ["rpcl", "ac-env"]
    variants = ["default"]
    seeds = [0]               # optional: these seeds instead of the suite's (fewer, for
                              # the expensive extras of a small preset)
    robots = ["cartpole"]     # optional: only on these tasks (default: every robot)
    episodes = "default"      # optional: E of these cells instead of the robot's: an int,
                              # a table {task = int}, or "default" (the method's own default,
                              # e.g. BC's 100 epochs, MaxEnt's 200 iterations)
    early_stop = true         # optional: these cells' early stopping (default: the suite's)

    [[robot]]                 # one block per task; add robots by adding blocks
    task = "cartpole"         # task id: robot or robot-variant
    demonstrator = "lqr-paper"            # RPCL learns from it; tables measure against it
    demonstrators = ["lqr-paper", "lqr"]  # evaluated only (default: [demonstrator])
    episodes = 600            # the budget E of this robot's learning cells
    overrides = {}            # config overrides for every learning cell of this robot
    methods = ["rpcl"]        # optional: only these methods on this robot
    surface = { x = "x", y = "theta", x_range = [-2.4, 2.4], y_range = [-0.21, 0.21] }
    episode_s = 0.2           # optional: rough seconds per training episode (only orders
                              # the cells, longest first, and seeds the time estimate)
    eval_states = 50          # optional: this robot's evaluation states (default: suite's)

Every value is checked against one typed schema before any work (:func:`parse_suite`:
strict types, finite numbers, evaluation sizes within the fixed set, hyper-parameters and
baseline settings typed by their fields), and every name is resolved (:func:`expand`): an
unknown robot, method or demonstrator, a demonstrator that does not drive its task, a group
naming a robot with no block, or a suite that would run no cell is a :class:`SuiteError`
reporting the file, the key, the value and why. Methods that do not apply to a robot
(MaxEnt IRL needs the tabular model of the discrete MountainCar) are skipped with a note.
A ``[[robot]]`` block with ``methods = []`` only evaluates its demonstrators. Two variants
that resolve to the same configuration on a robot (``gamma-0.9-0.995`` is the cart-pole's
default Γ) run once; the cell records the other names as aliases.

``early_stop = true`` (the suite's, or a group's for its cells): after training, each
learner cell scores its policy snapshots and final checkpoint on the task's validation
states, chooses one by the rule of :func:`benchmarks.early_stop.choose_on_validation` (the
highest validation success, then the better mean score, then the earlier episode), and
evaluates only that one on the cell's evaluation states; the store keeps it as the cell's
``early-stop`` evaluation with the choice, and the report's ``early_stop`` table shows it
beside the final policy (the experimenter's selection; every other table and the verdict
report the final policy). The option enters a cell's key only when on: turning it on runs
the cells again (a stored cell without an early-stopped result is never reported with
one), and a cell of two groups has it when either asks for it.

Limits (each refused in one line, before any work): a suite file of at most
:data:`MAX_SUITE_BYTES` characters, nested at most :data:`rpcl.schema.MAX_DEPTH` arrays or
tables deep, :data:`MAX_VARIANTS` variants, :data:`MAX_SEEDS` seeds (each in
``[0, 2**32)``), :data:`MAX_WORKERS` workers, E at most ``rpcl.config.SIZE_MAXIMA
["episodes"]``, and :data:`MAX_CELLS` training cells asked for (robots x methods x variants
x seeds, before the methods that do not apply are skipped).
"""

from benchmarks.suite.expand import (
    MAX_CELLS,
    available_methods,
    expand,
    method_supports,
    resolve_names,
    variant_overrides,
)
from benchmarks.suite.model import (
    DEFAULT_VARIANT,
    DEMONSTRATOR_PREFIX,
    PRESET_DIR,
    SOURCE_PACKAGES,
    Cell,
    Expansion,
    Group,
    RobotEntry,
    Suite,
    SuiteError,
    robot_entry,
    source_hash,
)
from benchmarks.suite.parse import (
    MAX_SEEDS,
    MAX_SUITE_BYTES,
    MAX_VARIANTS,
    MAX_WORKERS,
    load_suite,
    override_types,
    parse_suite,
    preset_names,
    read_toml,
    resolve_preset,
)

__all__ = [
    "DEFAULT_VARIANT",
    "DEMONSTRATOR_PREFIX",
    "MAX_CELLS",
    "MAX_SEEDS",
    "MAX_SUITE_BYTES",
    "MAX_VARIANTS",
    "MAX_WORKERS",
    "PRESET_DIR",
    "SOURCE_PACKAGES",
    "Cell",
    "Expansion",
    "Group",
    "RobotEntry",
    "Suite",
    "SuiteError",
    "available_methods",
    "expand",
    "load_suite",
    "method_supports",
    "override_types",
    "parse_suite",
    "preset_names",
    "read_toml",
    "resolve_names",
    "resolve_preset",
    "robot_entry",
    "source_hash",
    "variant_overrides",
]
