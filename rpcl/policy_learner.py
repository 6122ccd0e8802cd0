"""The policy-learner protocol: Algorithm 1's lines 15-18 and the θ⁺ roll-outs of line 27.

RPCL (:class:`rpcl.learner.RPCL`) is a reward learner beside a policy learner. The policy
learner owns θ: it rolls θ out from fresh initial states of the training stream, learns from
the rewards a :class:`rpcl.rewards.RewardSource` gives (g(s|φ), a control, or the
environment's), and, for the reward step, rolls out a frozen copy θ⁺ greedily or sampled
from given initial states. It never sees the environment reward unless the source is the
environment's.

Two kinds are implemented:

* ``policy_learner="ac"``: Algorithm 1's advantage actor-critic, one actor and one critic
  step per episode (:class:`rpcl.actor_critic.ActorCritic`), the default;
* ``"ppo"``, ``"sac"``, ``"dqn"``: stable-baselines3's algorithms (:mod:`rpcl.sb3`), which
  collect from a batched vector environment and learn on their own schedule; an episode is
  handed to the reward learner when it finishes.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from robots import Task
from rpcl.rewards import RewardSource
from rpcl.rollout import Trajectory

POLICY_LEARNERS = ("ac", "ppo", "sac", "dqn")


class PolicyLearner(Protocol):
    """What the reward learner needs of a policy learner.

    Attributes
    ----------
    task
        The task.
    rng
        The generator of the learner's own draws, which the reward learner shares for its
        inventory samples (line 25).
    env_steps
        Control steps the learner has taken (θ and θ⁺ roll-outs).
    """

    task: Task
    rng: np.random.Generator
    env_steps: int

    def learn_episode(self, rewards: RewardSource) -> tuple[Trajectory, dict[str, Any]]:
        """Lines 15-18: one episode of θ from a fresh s₀, and what θ learned from ``rewards``
        (the statistics of the policy step: ``actor_loss``, ``learned_return``...)."""
        ...

    def draw_s0(self) -> np.ndarray:
        """ "Initialize state s0" (lines 15 and 26): the training distribution's stream."""
        ...

    def freeze(self) -> Any:
        """Line 23: θ⁺ ← θ, a policy that later learning does not change."""
        ...

    def plus_rollouts(
        self, plus: Any, s0: np.ndarray, greedy: bool, record_states: bool = False
    ) -> list[Trajectory]:
        """Line 27: θ⁺ from each row of ``s0`` ``(K, state_dim)``, greedy or sampled; with
        ``record_states`` each trajectory keeps its full states (:attr:`Trajectory.states`)."""
        ...

    def state_dict(self) -> dict[str, Any]:
        """Plain data (tensors, arrays, scalars) that :meth:`load_state_dict` restores."""
        ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...

    def close(self) -> None:
        """Release what the learner holds (worker threads, simulators)."""
        ...
