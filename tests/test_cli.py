"""The ``rpcl`` command line: eval's JSON record, and the train / bench hand-offs."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
import types
from pathlib import Path

import numpy as np
import pytest

from controllers import load_demonstrator
from robots import RobotError, load_task
from rpcl.evaluation import evaluate

DESIGN_FIELDS = {
    "robot",
    "policy",
    "n_episodes",
    "initial_states",
    "score_mean",
    "score_std",
    "scores",
    "success_rate",
}


def test_eval_writes_the_design_json(run_cli, tmp_path, cartpole):
    path = tmp_path / "eval.json"
    rc, out, err = run_cli(
        "eval", "cartpole", "--policy", "lqr-paper", "--episodes", "25", "--json", path
    )
    assert rc == 0, err
    record = json.loads(path.read_text())
    assert DESIGN_FIELDS <= set(record)
    assert record["robot"] == "cartpole" and record["policy"] == "lqr-paper"
    assert record["n_episodes"] == 25 and len(record["scores"]) == 25
    assert record["initial_states"] == cartpole.evaluation_hash(25)
    direct = evaluate(cartpole, load_demonstrator("lqr-paper", cartpole), 25)
    assert record["scores"] == direct.scores.tolist()  # in the set's order
    assert record["score_mean"] == pytest.approx(np.mean(direct.scores))
    assert record["score_std"] == pytest.approx(np.std(direct.scores))
    assert record["success_rate"] == pytest.approx(np.mean(direct.success))
    assert record["policy_params"]["K"] == [-0.9299, -2.0221, 32.3251, 11.0069]
    # The printed table: mean ± std, median, success rate, wall time, the hash.
    assert f"{record['score_mean']:.2f} ± {record['score_std']:.2f}" in out
    assert "median" in out and "success rate" in out and "wall time" in out
    assert cartpole.evaluation_hash(25) in out
    assert not path.with_name("eval.json.tmp").exists()


def test_eval_demonstrator_parameters(run_cli, tmp_path):
    path = tmp_path / "e.json"
    rc, _, err = run_cli(
        "eval", "cartpole-continuous", "--policy", "lqr", "--episodes", "3", "--json", path,
        "--set", "r=5", "--set", "q_weights=[1, 10, 1, 1]",
    )  # fmt: skip
    assert rc == 0, err
    record = json.loads(path.read_text())
    assert record["robot"] == "cartpole-continuous"
    assert record["policy_params"]["R"] == 5.0 and record["policy_params"]["Q"] == [1, 10, 1, 1]


class ConstantPolicy:
    name = "constant-right"

    def reset(self, observation, state):
        pass

    def act(self, observation, state):
        return np.ones(len(observation), dtype=np.int64)


def test_eval_checkpoint(run_cli, tmp_path, monkeypatch):
    ckpt = tmp_path / "run"
    ckpt.mkdir()
    seen = {}

    def load_policy(path, task):
        seen["path"], seen["task"] = Path(path), task.task_id
        return ConstantPolicy()

    monkeypatch.setitem(
        sys.modules, "rpcl.checkpoint", types.SimpleNamespace(load_policy=load_policy)
    )
    out = tmp_path / "c.json"
    rc, _, err = run_cli("eval", "cartpole", "--policy", ckpt, "--episodes", "4", "--json", out)
    assert rc == 0, err
    assert seen == {"path": ckpt, "task": "cartpole"}
    record = json.loads(out.read_text())
    assert record["policy"] == "constant-right"
    assert all(s < 100 for s in record["scores"])  # always pushing right falls fast
    rc, _, err = run_cli("eval", "cartpole", "--policy", ckpt, "--set", "a=1")
    assert rc == 2 and "checkpoint" in err


def test_eval_checkpoint_errors(run_cli, tmp_path, monkeypatch):
    ckpt = tmp_path / "ckpt.pt"
    ckpt.write_bytes(b"")

    def refuse(path, task):
        raise RobotError(f"checkpoint {path} was trained on 'mountaincar'")

    monkeypatch.setitem(sys.modules, "rpcl.checkpoint", types.SimpleNamespace(load_policy=refuse))
    rc, _, err = run_cli("eval", "cartpole", "--policy", ckpt)
    assert rc == 2 and "trained on 'mountaincar'" in err
    monkeypatch.setitem(sys.modules, "rpcl.checkpoint", None)  # module missing
    rc, out, err = run_cli("eval", "cartpole", "--policy", ckpt)
    assert rc == 1 and "rpcl.checkpoint is not installed" in err and out == ""


def test_train_is_handed_to_rpcl_train(run_cli, monkeypatch):
    calls = []
    fake = types.SimpleNamespace(cli_train=lambda args: calls.append(args) or 0)
    monkeypatch.setitem(sys.modules, "rpcl.train", fake)
    rc, _, err = run_cli(
        "train", "cartpole", "--demonstrator", "lqr-paper", "--seed", "3", "--episodes", "50",
        "--out", "runs/x", "--set", "reward_lr=0.05", "--set", "gammas=[0.9,0.99]",
    )  # fmt: skip
    assert rc == 0, err
    (args,) = calls
    assert (args.robot, args.demonstrator, args.method, args.seed) == ("cartpole", "lqr-paper",
                                                                       "rpcl", 3)  # fmt: skip
    assert (args.episodes, args.out) == (50, "runs/x")
    assert args.set == ["reward_lr=0.05", "gammas=[0.9,0.99]"]  # typed by rpcl.train
    rc, _, _ = run_cli("train", "mountaincar", "--method", "bc", "--demonstrator", "energy")
    assert rc == 0 and calls[-1].method == "bc"


def test_set_as_the_help_writes_it(run_cli, tmp_path):
    """The help's own examples train: JSON (``stop="utility"``), a bare word, a bare list."""
    from rpcl.cli import SET_GRAMMAR

    assert '"utility"' in SET_GRAMMAR and "(stop=utility)" in SET_GRAMMAR
    assert "(gammas=0.9,0.995)" in SET_GRAMMAR
    for i, stop in enumerate(['stop="utility"', "stop=utility"]):
        out = tmp_path / f"run{i}"
        rc, _, err = run_cli(
            "train", "cartpole", "--demonstrator", "lqr", "--episodes", "2", "--out", out,
            "--set", stop, "--set", "gammas=0.9,0.995",
        )  # fmt: skip
        assert rc == 0, err
        config = json.loads((out / "config.json").read_text())["config"]
        assert (config["stop"], config["gammas"]) == ("utility", [0.9, 0.995])


def test_train_errors(run_cli, monkeypatch):
    def bad(args):
        raise ValueError("unknown method 'nope'")

    monkeypatch.setitem(sys.modules, "rpcl.train", types.SimpleNamespace(cli_train=bad))
    rc, _, err = run_cli("train", "cartpole", "--method", "nope")
    assert rc == 2 and "unknown method 'nope'" in err
    rc, _, err = run_cli("train", "nosuchbot", "--demonstrator", "lqr")
    assert rc == 2 and "unknown robot" in err
    monkeypatch.setitem(sys.modules, "rpcl.train", None)
    rc, _, err = run_cli("train", "cartpole", "--demonstrator", "lqr")
    assert rc == 1 and "'rpcl train' is not available" in err


def test_bench_is_handed_to_benchmarks_cli(run_cli, monkeypatch):
    calls = []
    fake = types.SimpleNamespace(
        cli_bench=lambda args: calls.append(("bench", args)) or 0,
        cli_check=lambda args: calls.append(("check", args)) or 3,
    )
    monkeypatch.setitem(sys.modules, "benchmarks.cli", fake)
    rc, _, err = run_cli("bench", "--preset", "paper", "--backend", "ray", "--workers", "4",
                         "--out", "results/p")  # fmt: skip
    assert rc == 0, err
    kind, args = calls[-1]
    assert kind == "bench"
    assert (args.preset, args.backend, args.workers, args.out) == ("paper", "ray", 4, "results/p")
    rc, _, _ = run_cli("bench")
    assert rc == 0 and (calls[-1][1].preset, calls[-1][1].backend) == ("quick", "local")
    rc, _, _ = run_cli("bench", "check", "--against", "ref.json")
    assert rc == 3  # the checker's exit code is passed through (a regression)
    kind, args = calls[-1]
    assert kind == "check" and args.against == "ref.json" and args.out is None
    run_cli("bench", "--out", "results/a", "check", "--against", "ref.json")
    assert calls[-1][1].out == "results/a"
    run_cli("bench", "check", "--against", "ref.json", "--out", "results/b")
    assert calls[-1][1].out == "results/b"
    assert run_cli("bench", "--backend", "dask")[0] == 2
    assert run_cli("bench", "check")[0] == 2  # --against is required
    monkeypatch.setitem(sys.modules, "benchmarks.cli", None)
    rc, _, err = run_cli("bench")
    assert rc == 1 and "benchmarks.cli" in err


def test_help_exits_0(run_cli):
    rc, out, _ = run_cli("--help")
    assert rc == 0 and "robots" in out and "eval" in out and "bench" in out


def test_console_script(tmp_path):
    """The installed ``rpcl`` entry point, in a real process (exit codes included)."""
    exe = Path(sys.executable).with_name("rpcl")
    if not exe.exists():
        pytest.skip("rpcl console script not installed next to this interpreter")
    path = tmp_path / "r.json"
    ok = subprocess.run(
        [exe, "eval", "mountaincar", "--policy", "energy", "--episodes", "5", "--json", path],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert ok.returncode == 0, ok.stderr
    assert json.loads(path.read_text())["initial_states"] == load_task(
        "mountaincar"
    ).evaluation_hash(5)
    bad = subprocess.run(
        [exe, "eval", "nosuchbot", "--policy", "energy"], capture_output=True, text=True,
        timeout=120,
    )  # fmt: skip
    assert bad.returncode == 2 and "unknown robot 'nosuchbot'" in bad.stderr
    assert "Traceback" not in bad.stderr


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_train_at_an_episode_end_with_a_checkpoint(tmp_path, run_cli, signum):
    """Ctrl-C or SIGTERM in a real process: ``rpcl train`` writes its checkpoint at the end
    of the current episode, exits 128 + signal, and the same command resumes from it."""
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "rpcl", "train", "cartpole", "--method", "ac-env",
           "--episodes", "1000000", "--out", str(out)]  # fmt: skip
    # SIGINT at its default (a background job's shell would start it ignored)
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    curve = out / "curve.csv"
    deadline = time.monotonic() + 120
    while not (curve.exists() and curve.stat().st_size > 0) and time.monotonic() < deadline:
        time.sleep(0.2)
    time.sleep(1.0)  # some episodes run
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signum, err
    assert "checkpoint written" in err and "Traceback" not in err
    from rpcl.checkpoint import load_checkpoint

    episode = load_checkpoint(out / "checkpoint.pt", resume=True)["learner"]["episode"]
    rows = curve.read_text().splitlines()[1:]
    assert episode > 0 and len(rows) == episode  # the curve ends where the checkpoint does
    rc, stdout, _ = run_cli("train", "cartpole", "--method", "ac-env", "--episodes",
                            episode + 3, "--out", out)  # fmt: skip
    assert rc == 0 and f"{episode + 3} episodes" in stdout
    assert len(curve.read_text().splitlines()[1:]) == episode + 3


def test_sigterm_raises_the_interrupt_ctrl_c_raises_within_any_command():
    """``rpcl.signals.sigterm_as_interrupt``: SIGTERM inside raises an ``Interrupted``
    (a ``KeyboardInterrupt``, exit 143), and the previous handler is back after."""
    import os

    from rpcl.signals import Interrupted, sigterm_as_interrupt

    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(Interrupted) as info, sigterm_as_interrupt():
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the handler runs before this returns
    assert isinstance(info.value, KeyboardInterrupt) and info.value.exit_code == 143
    assert signal.getsignal(signal.SIGTERM) is before
