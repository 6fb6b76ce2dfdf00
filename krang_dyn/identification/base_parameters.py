r"""The identifiable combinations of the inertial parameters: the column space of the stacked regressor.

Stacking :meth:`~krang_dyn.model.robot.WheeledRobot.regressor` at many states gives
``W`` (``(N n_speeds, p)``, ``p = 10 (njoints - 1)``).  Its QR factorization with column pivoting,
``W P = Q R``, splits the columns into ``r = rank W`` independent ones (``P_b``) and the rest
(``P_d``), with ``W P_d = W P_b R_11^{-1} R_12``.  So

    W pi = W_b beta,     beta = K pi,     K = P_b^T + R_11^{-1} R_12 P_d^T,

and the ``r`` *base parameters* ``beta`` are all that wheel torques, joint torques and the
passive pitch's row can ever tell: two inertias with the same ``K pi`` give the same
``A udot + C u + Q`` at every state.  What is lost (the null space of ``K``) is of three kinds,
:meth:`BaseParameters.explain` lists them for the robot at hand:

- parameters with a zero column, which never act on any speed: a massless root frame's, the
  rotational inertia of a body about axes it can never turn about (the planar root turns only
  about the vertical), the wheels' inertia about any axis but the spin axis on a base whose
  wheels only spin and follow the heading;
- parameters that act only together with a parent's: a joint's body is seen from its own
  axis outwards only through the combination it adds to the body it hangs from (mass moved
  along a joint axis, the inertia about the axis itself as a sum with the children's);
- with ideal rolling the wheels' masses and the chassis's add up: every body that moves
  rigidly with the axle contributes only to the lumped base terms.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from krang_dyn.errors import InvalidInputError, RollingContactError
from krang_dyn.model.robot import WheeledRobot

RANK_TOLERANCE = 1e-9
"""A pivot ``|R_ii|`` below this times the largest ``|R_00|`` counts as zero (relative, after column scaling)."""


@dataclass(frozen=True)
class BaseParameters:
    """The base parameters of a robot.

    Attributes:
        K: shape ``(r, p)``: ``beta = K pi`` (``pi`` as :meth:`~krang_dyn.model.robot.WheeledRobot.dynamic_parameters`).
        independent: the ``r`` parameter indices whose regressor columns span the rest, shape ``(r,)``.
        names: ``names[i]``, the parameter name of ``independent[i]`` (``"<joint>.<parameter>"``).
        zero: indices of the parameters whose column is zero at every sampled state (no effect at all).
        parameter_names: a name per entry of ``pi``.
    """

    K: np.ndarray
    independent: np.ndarray
    names: tuple[str, ...]
    zero: np.ndarray
    parameter_names: tuple[str, ...]

    @property
    def rank(self) -> int:
        """``r``: how many combinations of the parameters the torques can tell."""
        return int(self.K.shape[0])

    def of(self, parameters: np.ndarray) -> np.ndarray:
        """``beta = K pi``, shape ``(r,)``."""
        return self.K @ parameters

    def regressor(self, Y: np.ndarray) -> np.ndarray:
        """``Y_b``, the columns of ``Y`` (shape ``(rows, p)``) that carry ``beta``: ``Y pi = Y_b beta``."""
        return Y[:, self.independent]

    def explain(self) -> str:
        """What the torques can and cannot tell about this robot's inertial parameters, in words."""
        p = self.K.shape[1]
        lines = [
            f"{self.rank} of the {p} inertial parameters (10 per body) can be identified, as combinations "
            f"(beta = K pi); {p - self.rank} directions of pi change no torque at any state."
        ]
        by_body: dict[str, list[str]] = {}
        for i in self.zero:
            body, name = self.parameter_names[i].rsplit(".", 1)
            by_body.setdefault(body, []).append(name)
        for body, names in by_body.items():
            what = "all ten parameters" if len(names) == 10 else ", ".join(names)
            lines.append(f"- body of {body}: {what} never act on any speed (zero regressor column).")
        lumped = sorted(set(range(p)) - set(self.independent.tolist()) - set(self.zero.tolist()))
        if lumped:
            per: dict[str, list[str]] = {}
            for i in lumped:
                body, name = self.parameter_names[i].rsplit(".", 1)
                per.setdefault(body, []).append(name)
            lines.append(
                "- seen only lumped with others (each such column is a combination of the base columns; "
                "beta holds the sums): " + "; ".join(f"{body}: {', '.join(names)}" for body, names in per.items())
            )
        return "\n".join(lines)


def random_states(
    robot: WheeledRobot, count: int, rng: np.random.Generator, speed: float = 1.0
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """``count`` random ``(q, u, udot)`` inside the joint limits, every wheel on the ground.

    Joint coordinates uniform within their limits (``(-pi, pi]`` if unbounded), the pitch (if
    any) within +-0.5 rad, the base's position, heading and wheel angles anywhere; ``u`` and
    ``udot`` normal of scale ``speed`` (``u`` made admissible).  Configurations the wheels cannot
    be grounded in are drawn again.
    """
    model = robot.model
    names = robot.coordinate_names
    states: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    attempts = 0
    while len(states) < count:
        attempts += 1
        if attempts > 20 * count:
            raise InvalidInputError("robot", "configurations whose wheels can be put on the ground", "none found")
        values = {}
        for name in names:
            joint_id = robot.joint_coordinate_ids.get(name)
            if name == robot.pitch_coordinate:
                values[name] = rng.uniform(-0.5, 0.5)
            elif joint_id is not None and joint_id not in robot.wheel_joint_ids:
                joint = model.joints[joint_id]
                low, high = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
                if joint.nq == 2 or not (np.isfinite(low) and np.isfinite(high)) or high - low > 2 * np.pi:
                    low, high = -np.pi, np.pi
                values[name] = rng.uniform(low, high)
            elif name in robot.position_coordinates:
                values[name] = rng.uniform(-1.0, 1.0)
            else:
                values[name] = rng.uniform(-np.pi, np.pi)
        try:
            q = robot.on_ground(robot.configuration(values))
            u = robot.admissible_speeds(q, speed * rng.standard_normal(robot.n_speeds))
        except RollingContactError:
            continue
        states.append((q, u, speed * rng.standard_normal(robot.n_speeds)))
    return states


def base_parameters(
    robot: WheeledRobot, count: int = 40, seed: int = 0, tolerance: float = RANK_TOLERANCE
) -> BaseParameters:
    """The base parameters of ``robot`` from its regressor stacked at ``count`` random states.

    Columns are scaled to unit norm before the pivoted QR, so that the rank test is relative
    to each parameter's own effect; ``K`` is mapped back to unscaled ``pi``.
    """
    if not isinstance(count, int) or count < 1:
        raise InvalidInputError("count", "a positive int", repr(count))
    rng = np.random.default_rng(seed)
    W = np.vstack([robot.regressor(q, u, udot) for q, u, udot in random_states(robot, count, rng)])
    return from_regressor(W, robot.parameter_names(), tolerance)


def from_regressor(
    W: np.ndarray, parameter_names: tuple[str, ...], tolerance: float = RANK_TOLERANCE
) -> BaseParameters:
    """The base parameters of a stacked regressor ``W`` (shape ``(rows, p)``)."""
    norms = np.linalg.norm(W, axis=0)
    scale = norms.max()
    zero = np.flatnonzero(norms <= tolerance * scale)
    live = np.flatnonzero(norms > tolerance * scale)
    Ws = W[:, live] / norms[live]
    _, R, P = scipy.linalg.qr(Ws, mode="economic", pivoting=True)
    diagonal = np.abs(np.diag(R))
    r = int(np.sum(diagonal > tolerance * diagonal[0]))
    R11, R12 = R[:r, :r], R[:r, r:]
    combination = scipy.linalg.solve_triangular(R11, R12)  # scaled dependent columns = scaled base ones @ this
    p = W.shape[1]
    independent = live[P[:r]]
    dependent = live[P[r:]]
    K = np.zeros((r, p))
    K[np.arange(r), independent] = 1.0
    # W[:, d] / n_d = sum_b W[:, b] / n_b * combination[b, d], so
    # beta_b = pi_b + sum_d n_d / n_b * combination[b, d] * pi_d
    K[:, dependent] = combination * norms[dependent][None, :] / norms[independent][:, None]
    order = np.argsort(independent)  # base parameters in pi's order
    K, independent = K[order], independent[order]
    return BaseParameters(
        K=K,
        independent=independent,
        names=tuple(parameter_names[i] for i in independent),
        zero=zero,
        parameter_names=tuple(parameter_names),
    )
