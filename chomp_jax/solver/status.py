"""Statuses of a solve: one enumeration, each member with its name and message."""

from __future__ import annotations

import enum


class Status(enum.IntEnum):
    """Outcome of a solve, stored as an int32 in ``Result.status`` (as optimistix's RESULTS).

    Only ``SUCCESS`` means the fine-resolution check passed; every other member says why
    the returned trajectory is not valid.
    """

    SUCCESS = 0
    MAX_ITERATIONS = 1
    IN_COLLISION = 2
    NONFINITE = 3
    INFEASIBLE_ENDPOINTS = 4
    JOINT_LIMITS = 5
    CHECK_TOO_COARSE = 6
    CONSTRAINT_VIOLATED = 7
    NO_IK_SOLUTION = 8
    POSE_NOT_REACHED = 9

    @property
    def message(self) -> str:
        """What the status means, in one sentence."""
        return _MESSAGES[self]

    @property
    def label(self) -> str:
        """The short lower-case name used in results files (e.g. ``"max_iterations"``)."""
        return self.name.lower()


_MESSAGES = {
    Status.SUCCESS: "collision-free within joint limits at the check resolution (and every "
                    "constraint term satisfied)",
    Status.MAX_ITERATIONS: "iteration budget used up while the trajectory was still in "
                           "collision",
    Status.IN_COLLISION: "optimizer converged (stalled) with the trajectory still in collision",
    Status.NONFINITE: "a non-finite value appeared during optimization",
    Status.INFEASIBLE_ENDPOINTS: "start or goal configuration is itself in collision",
    Status.JOINT_LIMITS: "the trajectory leaves the joint limits",
    Status.CHECK_TOO_COARSE: "collision-free at the checked points, but the check was coarser "
                             "than the resolution",
    Status.CONSTRAINT_VIOLATED: "collision-free within joint limits, but a constraint term is "
                                "negative at a checked configuration (Result.constraint_min)",
    Status.NO_IK_SOLUTION: "no valid IK solution of the pose goal (unreachable, outside the "
                           "joint limits or in collision from every IK seed)",
    Status.POSE_NOT_REACHED: "collision-free within joint limits, but the last waypoint is "
                             "outside the pose goal's tolerances",
}

STATUS_NAMES: tuple[str, ...] = tuple(s.label for s in Status)
"""Short names by status code."""


def status_name(code: int) -> str:
    """Short name of a status code (e.g. ``"success"``)."""
    return Status(int(code)).label


def status_message(code: int) -> str:
    """Readable message of a status code."""
    return Status(int(code)).message
