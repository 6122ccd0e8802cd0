"""Per-step solve time of the drone MPC over whole landings, against the control period.

``python -m benchmarks.mpc_timing [--states 5] [--solver daqp] [--horizon 20]`` lands the
drone from the first few states of the task's evaluation set and prints the median, 99th
percentile and worst wall time of the QP solves, and their ratio to the control period (a
ratio below 1 means the MPC keeps up in real time on this machine).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from controllers.drone_mpc import DroneMPC
from robots import load_task


def mpc_timing(n_states: int = 5, solver: str = "daqp", horizon: int = 20) -> dict[str, Any]:
    """Land from ``n_states`` evaluation states, one episode at a time; time every solve.

    Episodes run one after the other (batch of one) so that each timed solve is one
    control period of one drone, as it would run on board. The first solve, which pays for
    CasADi's one-off set-up, is included in the worst case.
    """
    task = load_task("crazyflie-thrust")
    mpc = DroneMPC(task, horizon=horizon, solver=solver)
    landed = 0
    for state in task.evaluation_states(n_states):
        sim = task.make_simulator(1)
        sim.set_state(state[None, :])
        s = sim.get_state()
        mpc.reset(task.observe(s), s)
        for _ in range(task.time_limit):
            result = task.step(sim, mpc.act(task.observe(s), s))
            s = sim.get_state()
            if result.reached[0] or result.failed[0]:
                landed += int(result.reached[0])
                break
    times = np.array(mpc.solve_times)
    period = task.control_period
    return {
        "solver": solver,
        "horizon": horizon,
        "episodes": n_states,
        "landed": landed,
        "solves": int(mpc.solves),
        "failures": int(mpc.failures),
        "control_period_ms": 1e3 * period,
        "median_ms": 1e3 * float(np.median(times)),
        "p99_ms": 1e3 * float(np.percentile(times, 99)),
        "worst_ms": 1e3 * float(times.max()),
        "median_ratio": float(np.median(times) / period),
        "worst_ratio": float(times.max() / period),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=5, help="landings to time (default 5)")
    parser.add_argument("--solver", default="daqp", help="CasADi conic plugin (default daqp)")
    parser.add_argument("--horizon", type=int, default=20, help="MPC horizon N (default 20)")
    args = parser.parse_args(argv)
    if args.states < 1 or args.horizon < 1:
        print("error: --states and --horizon must be positive", file=sys.stderr)
        return 2
    r = mpc_timing(args.states, args.solver, args.horizon)
    print(
        f"MPC ({r['solver']}, N={r['horizon']}): {r['solves']} solves over {r['episodes']} "
        f"landings ({r['landed']} inside the circle), {r['failures']} failed solves"
    )
    print(
        f"solve time median {r['median_ms']:.3f} ms, p99 {r['p99_ms']:.3f} ms, "
        f"worst {r['worst_ms']:.3f} ms; control period {r['control_period_ms']:.1f} ms "
        f"(median {r['median_ratio']:.3f}, worst {r['worst_ratio']:.3f} of it)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
