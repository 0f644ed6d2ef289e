"""The whole-trajectory d2 problem, stated as mathematics (no transcription here).

    minimise over d2(t):  ∫ (tau3² + tau4² + tau5²) dt + rho ∫ d2ddot² dt
    subject to            Q(t) = IGM(X(t), d2(t), branch)        task met exactly (eq. 11)
                          d2_min <= d2 <= d2_max                 stroke
                          |d2dot| <= d2_speed, |d2ddot| <= d2_accel
                          theta_i(t) in range_i                  joint ranges where given
                          |c4(t)| <= 1 - margin                  reachable everywhere

tau are the static holding torques with the contact force (eq. 23). ``transcription`` turns this
into an NLP on the trajectory's sample grid; ``solver`` hands the NLP to IPOPT.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocp.base.scenario import Branch, Limits, Scenario
from ocp.task.planner import Trajectory


@dataclass(frozen=True)
class D2Problem:
    """Data of the problem: the task, the branch, the model parameters, limits and weights."""

    traj: Trajectory
    branch: Branch
    params: np.ndarray
    limits: Limits
    smoothness: float      # rho [N^2 s^4]
    reach_margin: float    # keep |c4| <= 1 - reach_margin

    @property
    def ranged_joints(self) -> tuple[int, ...]:
        """Revolute joints 3-5 with a range (theta1 does not depend on d2)."""
        return tuple(j for j in (3, 4, 5) if j in self.limits.joint_ranges())


def problem(traj: Trajectory, scenario: Scenario, branch: Branch) -> D2Problem:
    """The d2 problem of ``scenario`` along ``traj`` on one IGM branch."""
    return D2Problem(traj, branch, scenario.robot.params(), scenario.limits,
                     scenario.ocp.smoothness, scenario.ocp.reach_margin)
