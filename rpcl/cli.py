"""The ``rpcl`` command line (docs/architecture.md).

::

    rpcl robots [--json [FILE]] [--check NAME]
    rpcl eval ROBOT --policy NAME|CHECKPOINT [--episodes N] [--json FILE] [--video DIR]
              [--set key=value ...]
    rpcl record ROBOT --demonstrator NAME --episodes N --out FILE [--seed S] [--set k=v ...]
    rpcl train ROBOT --demonstrator NAME [--method M] [--seed S] [--episodes E] [--out DIR]
               [--set key=value ...]
    rpcl bench [--preset quick|paper|FILE|perf|perf-quick] [--backend local|ray]
               [--workers W] [--out DIR] [--address RAY_ADDRESS]
    rpcl bench check --against FILE [--results DIR | --out DIR]

This is wiring (with :mod:`rpcl.robot_commands`, :mod:`rpcl.train` and ``benchmarks/``;
``.importlinter`` holds the rest of ``rpcl`` to being a library): it resolves names through
the registries (robots, demonstrators) and calls into the parts. ``robots`` is
:mod:`rpcl.robot_commands`; ``train`` and ``bench`` are handed to ``rpcl.train.cli_train``
and ``benchmarks.cli.cli_bench`` / ``cli_check``, imported only when used.

Exit codes (also in ``--help`` and the README): 0 success; 1 results regress (``bench
check``) or cells failed (``bench``), or a failure that is not the input's (a failed write,
a part of the package that is not installed); 2 bad input (every :class:`robots.RobotError`
and ``ValueError``: arguments, names, values, files; one line on stderr); 130 interrupted;
143 stopped by SIGTERM (:mod:`rpcl.signals`).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from robots import RobotError, Task, load_task
from rpcl.config import hyperparameter_help
from rpcl.files import check_output_file
from rpcl.robot_commands import cmd_robots
from rpcl.signals import sigterm_as_interrupt

PROG = "rpcl"


class CommandUnavailableError(RuntimeError):
    """A subcommand's implementation is not installed (exit code 1)."""


# -- helpers ------------------------------------------------------------------------------
EXIT_CODES = """exit status:
  0    success
  1    results regress (bench check) or cells failed (bench); another failure
       that is not the input's (a failed write, a part not installed)
  2    bad input: arguments, names, values, files (one line on stderr says which)
  130  interrupted (Ctrl-C); run the same command again to resume (`rpcl train`
       stops at the end of its episode with a checkpoint; a second Ctrl-C stops at once)
  143  stopped by SIGTERM (kill, a batch scheduler): as by Ctrl-C"""

SET_GRAMMAR = (
    'VALUE is JSON (3, 0.1, true, [32,32], "utility"); a bare word is a string '
    "(stop=utility), a bare a,b a list (gammas=0.9,0.995), none/off an unset option; types "
    "are checked strictly"
)


def _positive_int(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {n}")
    return n


def _seed(text: str) -> int:
    """A training seed: an integer in ``[0, rpcl.config.MAX_SEED]`` (argparse names --seed)."""
    from rpcl.config import MAX_SEED

    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if not 0 <= n <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"must be in [0, {MAX_SEED}], got {n}")
    return n


@contextmanager
def _importing(module: str, command: str) -> Iterator[None]:
    """Around the import of ``module``, the part that implements ``command``: a part that
    is not installed is a :class:`CommandUnavailableError` (exit code 1), not a traceback.

    The imports themselves are written out where they are used (inside the command, so that
    ``rpcl robots`` does not load the learner), which keeps them visible to import-linter.
    """
    try:
        yield
    except ModuleNotFoundError as exc:
        if exc.name is None or module == exc.name or module.startswith(exc.name + "."):
            raise CommandUnavailableError(
                f"'{PROG} {command}' is not available: module {module} is not installed "
                "in this checkout"
            ) from exc
        raise CommandUnavailableError(
            f"'{PROG} {command}' is not available: {module} needs the missing module {exc.name!r}"
        ) from exc
    except ImportError as exc:  # the module is there, the function is not
        raise CommandUnavailableError(f"'{PROG} {command}' is not available: {exc}") from exc


def _exit_code(value: Any) -> int:
    return value if isinstance(value, int) and not isinstance(value, bool) else 0


# -- policies -----------------------------------------------------------------------------
def demonstrator_params(
    name: str, pairs: Sequence[str] | None, task: Task | None = None
) -> dict[str, Any]:
    """``--set key=value`` strings as parameters of demonstrator ``name`` (for ``task``: the
    class that drives it, a specialisation included), typed by its constructor's annotations
    (:mod:`rpcl.schema`'s grammar); unknown keys raise."""
    if not pairs:
        return {}
    from controllers import demonstrator_classes
    from rpcl.schema import parse_assignments, signature_types

    cls = demonstrator_classes().get(name)
    if cls is None:  # load_demonstrator names the known ones
        return {}
    if task is not None:
        cls = cls.for_task(task)  # a robot's specialisation takes its own parameters
    types = signature_types(cls.__init__, exclude=("task",))
    return parse_assignments(pairs, types, f"parameter of demonstrator {name!r}")


def load_named_demonstrator(name: str, task: Task, pairs: Sequence[str] | None) -> Any:
    """Build demonstrator ``name`` for ``task`` with ``--set`` parameters; bad names,
    parameters or values raise."""
    from controllers import load_demonstrator

    return load_demonstrator(name, task, **demonstrator_params(name, pairs, task))


def resolve_policy(spec: str, task: Task, pairs: Sequence[str] | None) -> tuple[Any, str, dict]:
    """``--policy``: a registered demonstrator name, or a checkpoint (an existing path).

    Returns
    -------
    tuple
        ``(policy, name for results, parameters)``.
    """
    from importlib.metadata import entry_points

    from controllers import ENTRY_POINT_GROUP, demonstrators_for

    names = {ep.name for ep in entry_points(group=ENTRY_POINT_GROUP)}
    path = Path(spec)
    is_name = spec in names and "/" not in spec and "\\" not in spec
    if not is_name and path.exists():
        if pairs:
            raise ValueError("--set applies to demonstrators, not to a checkpoint")
        with _importing("rpcl.checkpoint", "eval --policy CHECKPOINT"):
            from rpcl.checkpoint import load_policy
        policy = load_policy(path, task)
        return policy, str(getattr(policy, "name", None) or spec), {}
    if not is_name:
        known = ", ".join(demonstrators_for(task.name, task.variant)) or "none"
        raise RobotError(
            f"unknown policy {spec!r} for {task.task_id}: not a registered demonstrator "
            f"(available: {known}) and no checkpoint file or directory of that name"
        )
    policy = load_named_demonstrator(spec, task, pairs)
    return policy, spec, policy.params()


# -- rpcl eval ----------------------------------------------------------------------------
def cmd_eval(args: argparse.Namespace) -> int:
    """``rpcl eval``: the policy on the first N states of the robot's fixed evaluation set.

    Progress on stderr once the work runs a few seconds (:mod:`rpcl.progress`); the printed
    wall time covers all of it: loading, the evaluation and the videos.
    """
    from rpcl.evaluation import evaluate
    from rpcl.progress import Progress
    from rpcl.tables import evaluation_summary

    start = time.perf_counter()
    task = load_task(args.robot)
    out = check_output_file(args.json, "--json") if args.json else None
    n = args.episodes
    task.evaluation_states(n)  # validates n against the set's size before any work
    renderer = _video_renderer(task, args.video) if args.video else None
    policy, name, used = resolve_policy(args.policy, task, args.set)
    with Progress(f"eval {name} on {task.task_id}", task.time_limit) as progress:

        def on_step(steps: int, ended: int) -> None:
            progress.update(steps, note=f"{ended}/{n} episodes ended")

        result = evaluate(
            task, policy, n, policy_name=name, record=renderer is not None, on_step=on_step
        )
    result.extra.update(
        {
            "policy_params": used,
            "score_name": task.score_name,
            "rpcl_bench_version": _version(),
        }
    )
    paths: list[Path] = []
    video_s = 0.0
    if renderer is not None:
        from rpcl.video import write_videos

        video_start = time.perf_counter()
        paths = write_videos(task, renderer, result.trajectories or [], Path(args.video), name)
        video_s = time.perf_counter() - video_start
    print(evaluation_summary(task, name, result, time.perf_counter() - start, video_s))
    if out is not None:
        result.write_json(out)
        print(f"wrote           {out}")
    if paths:
        print(f"videos          {len(paths)} MP4 in {args.video} ({paths[0].name} ...)")
    return 0


def _video_renderer(task: Task, directory: str) -> Any:
    """``--video DIR`` checked before any work (:func:`rpcl.video.video_renderer`)."""
    from rpcl.video import VideoUnavailableError, video_renderer

    try:
        return video_renderer(task, directory)  # no GL backend, no renderer: exit code 2
    except VideoUnavailableError as exc:
        raise CommandUnavailableError(str(exc)) from None


def _version() -> str | None:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("rpcl-bench")
    except PackageNotFoundError:
        return None


# -- rpcl record --------------------------------------------------------------------------
def cmd_record(args: argparse.Namespace) -> int:
    """``rpcl record``: demonstrations from training initial states into one ``.npz``."""
    from rpcl.demonstrations import record_demonstrations, training_initial_states

    task = load_task(args.robot)
    out = check_output_file(args.out, "--out")
    demonstrator = load_named_demonstrator(args.demonstrator, task, args.set)
    states = training_initial_states(task, args.episodes, args.seed)
    demos = record_demonstrations(
        task,
        demonstrator,
        states,
        name=args.demonstrator,
        params=demonstrator.params(),
        record_actions=not args.no_actions,
        seed=args.seed,
    )
    demos.save(out)
    lengths = demos.lengths
    print(
        f"recorded {len(demos)} episodes of {args.demonstrator} on {task.task_id} "
        f"(training seed {args.seed}; {int(lengths.sum())} steps, mean length "
        f"{lengths.mean():.1f}; initial states {demos.initial_states_hash}) -> {out}"
    )
    return 0


# -- rpcl train / bench: implemented elsewhere --------------------------------------------
def cmd_train(args: argparse.Namespace) -> int:
    """``rpcl train``: handed to ``rpcl.train.cli_train(args)`` (which types ``--set``)."""
    load_task(args.robot)  # unknown robots fail here, before the learner is imported
    with _importing("rpcl.train", "train"):
        from rpcl.train import cli_train
    return _exit_code(cli_train(args))


def cmd_bench(args: argparse.Namespace) -> int:
    """``rpcl bench`` / ``rpcl bench check``: handed to ``benchmarks.cli``."""
    if args.bench_command == "check":
        with _importing("benchmarks.cli", "bench check"):
            from benchmarks.cli import cli_check
        return _exit_code(cli_check(args))
    with _importing("benchmarks.cli", "bench"):
        from benchmarks.cli import cli_bench
    return _exit_code(cli_bench(args))


# -- parser -------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``rpcl`` (every subcommand)."""
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="RPCL Bench: robots, demonstrators, evaluation, training and benchmarks.",
        epilog=EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--debug", action="store_true", help="show the traceback of an error instead of a message"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    sub_kw = {"epilog": EXIT_CODES, "formatter_class": argparse.RawDescriptionHelpFormatter}

    p = sub.add_parser(
        "robots",
        **sub_kw,
        help="list registered robots, their tasks and demonstrators",
        description="List every registered robot's tasks and demonstrators. A broken robot "
        "(one the plug-in checks leave out, or one that fails when built) is named on stderr, "
        "one line per problem with its fix, and makes the exit status 2; the healthy robots "
        "are listed all the same.",
    )
    p.add_argument(
        "--json",
        nargs="?",
        const="-",
        metavar="FILE",
        help="machine-readable listing: to FILE, or stdout without FILE",
    )
    p.add_argument(
        "--check",
        metavar="NAME",
        help="run every plug-in check on robot NAME (its entry point, MJCF and spec)",
    )
    p.add_argument(
        "--new",
        nargs=2,
        metavar=("NAME", "DIR"),
        help="write a new robot's distribution into DIR from the template (robots/README.md)",
    )
    p.set_defaults(func=cmd_robots)

    p = sub.add_parser(
        "eval", **sub_kw, help="evaluate a policy on the robot's fixed initial-state set"
    )
    p.add_argument("robot", metavar="ROBOT", help="robot or robot-variant, e.g. cartpole")
    p.add_argument(
        "--policy",
        required=True,
        metavar="NAME|CHECKPOINT",
        help="a demonstrator name or the path of a saved checkpoint",
    )
    p.add_argument(
        "--episodes",
        type=_positive_int,
        default=1000,
        metavar="N",
        help="the first N states of the fixed set (default: all 1000)",
    )
    p.add_argument("--json", metavar="FILE", help="write the result record to FILE")
    p.add_argument(
        "--video",
        metavar="DIR",
        help="write one MP4 per episode into DIR (MuJoCo robots; headless through EGL)",
    )
    _add_set(p, "demonstrator parameter")
    p.set_defaults(func=cmd_eval)

    p = sub.add_parser(
        "record", **sub_kw, help="record demonstrations from training initial states"
    )
    p.add_argument("robot", metavar="ROBOT")
    p.add_argument("--demonstrator", required=True, metavar="NAME")
    p.add_argument("--episodes", type=_positive_int, required=True, metavar="N")
    p.add_argument("--out", required=True, metavar="FILE", help="the .npz file to write")
    p.add_argument(
        "--seed", type=_seed, default=0, metavar="S", help="training seed (task.training_rng)"
    )
    p.add_argument("--no-actions", action="store_true", help="keep states only")
    _add_set(p, "demonstrator parameter")
    p.set_defaults(func=cmd_record)

    p = sub.add_parser(
        "train",
        **{**sub_kw, "epilog": f"{hyperparameter_help()}\n\n{EXIT_CODES}"},
        help="run RPCL (or --method BASELINE) and save a checkpoint",
    )
    p.add_argument("robot", metavar="ROBOT")
    p.add_argument(
        "--demonstrator",
        metavar="NAME",
        help="the demonstrator learned from (methods using the env reward need none)",
    )
    p.add_argument("--method", default="rpcl", metavar="METHOD", help="default: rpcl")
    p.add_argument("--seed", type=_seed, default=0, metavar="S", help="in [0, 2**32)")
    p.add_argument(
        "--episodes", type=_positive_int, default=None, metavar="E", help="training episodes"
    )
    p.add_argument("--out", default=None, metavar="DIR", help="checkpoint directory")
    _add_set(p, "hyper-parameter (an RPCLConfig field, paper_literal=true) or baseline setting")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("bench", **sub_kw, help="run a benchmark suite (resumes finished work)")
    p.add_argument(
        "--preset",
        default="quick",
        metavar="PRESET",
        help="a suite: quick (default), paper, or a suite FILE.toml; or the performance "
        "figures (not a suite; each figure beside a limit measured in the same run, "
        "written to --out, default results/perf): perf (every figure, the paper's "
        "training budgets on the crazyflie and the walker included) or "
        "perf-quick (shorter runs, the walker's budget not run)",
    )
    p.add_argument("--backend", choices=("local", "ray"), default="local")
    p.add_argument("--workers", type=_positive_int, default=None, metavar="W")
    p.add_argument("--out", default=None, metavar="DIR", help="results directory")
    p.add_argument("--address", default=None, metavar="RAY_ADDRESS", help="an existing Ray cluster")
    p.set_defaults(func=cmd_bench, bench_command=None)
    bench_sub = p.add_subparsers(dest="bench_command", metavar="check")
    c = bench_sub.add_parser("check", **sub_kw, help="exit non-zero where results regress")
    c.add_argument("--against", required=True, metavar="FILE", help="reference results")
    # SUPPRESS: `rpcl bench --out DIR check ...` keeps the DIR given before `check`.
    c.add_argument(
        "--out", default=argparse.SUPPRESS, metavar="DIR", help="results directory to check"
    )
    c.add_argument("--results", default=None, metavar="DIR", help="same as --out")
    return parser


def _add_set(parser: argparse.ArgumentParser, what: str) -> None:
    """The repeatable ``--set key=value`` option (:mod:`rpcl.schema`'s one grammar)."""
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="key=value",
        help=f"{what}, repeatable. {SET_GRAMMAR}",
    )


def _show_warning(message: Any, category: type, *args: Any, **kwargs: Any) -> None:
    print(f"{PROG}: warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``rpcl`` with ``argv`` (default: ``sys.argv[1:]``); return the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: 2 for bad arguments, 0 for --help
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("once")  # e.g. a broken demonstrator: say it once
            warnings.showwarning = _show_warning
            with sigterm_as_interrupt():
                return int(args.func(args))
    except BrokenPipeError:  # `rpcl robots | head`
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except (RobotError, ValueError) as exc:
        if args.debug:
            raise
        print(f"{PROG} {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except CommandUnavailableError as exc:
        if args.debug:
            raise
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:
        if args.debug:
            raise
        print(f"{PROG} {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:  # Ctrl-C, or rpcl.signals.Interrupted
        saved = "; checkpoint written" if getattr(exc, "checkpointed", False) else ""
        print(f"{PROG}: interrupted ({exc or 'SIGINT'}{saved})", file=sys.stderr)
        return getattr(exc, "exit_code", 130)


if __name__ == "__main__":
    sys.exit(main())
