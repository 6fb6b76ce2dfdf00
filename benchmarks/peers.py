"""Krang's balanced drive in its peers: MuJoCo (RK4, implicitfast) and Pinocchio's KKT loop, beside ours.

Every peer runs the same 2 s manoeuvre (:func:`drive`: forward to 0.5 m/s and turning at
0.3 rad/s) under the same :class:`~krang_dyn.control.balance.BalanceController` at 2 ms, from
the same equilibrium, and is scored by

* its cost per simulated millisecond (``make bench`` times it against ours, interleaved:
  ``workloads.py``);
* its **slip**: the distance the wheels' contact points travel over the ground [m]
  (``integral |v_contact| dt`` over both wheels; zero for ideal rolling);
* its **energy error**: the largest ``|E(t) - E(0) - W(t)|`` [J], ``W`` the actuators' work.

The peers:

* **MuJoCo** on an MJCF written here from Krang's Pinocchio model (:func:`mjcf`: the same
  bodies, joints, inertias; a free root; the wheels as cylinders on a plane; each motor a fixed
  tendon with the columns of ``robot.full_input_matrix``, so the wheel motors react on the
  chassis as in the URDF's description), stepped by ``mj_step`` with ``RK4`` or ``implicitfast``
  at 1 ms, its soft contacts at MuJoCo's defaults;
* **Pinocchio's KKT loop**: the full model with the rolling constraint ``G v = 0``
  (``pin.forwardDynamics(model, data, q, v, tau, G, 0)``, ``G`` the constant null space of
  ``S^T``) in a plain RK4 loop, positions by ``pin.integrate`` of each stage's velocity.

``python benchmarks/peers.py`` prints the table; ``--mjcf PATH`` writes the MJCF.  MuJoCo is the
``bench`` extra (``pip install 'krang-dyn[bench]'``).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import scipy.linalg

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import krang
from krang_dyn import BalanceController, simulate
from krang_dyn.control.balance import Reference

DURATION = 2.0
"""Length of the manoeuvre [s]."""
DT = 1e-3
"""Step of every peer [s] (ours also at the control period)."""
PERIOD = 2e-3
"""The controller's period [s]."""


def drive(t: float) -> Reference:
    """Forward at up to 0.5 m/s after a smooth 0.5 s ramp, turning at 0.3 rad/s."""
    ramp = 0.5
    if t < ramp:
        s, v = 0.5 * (t**3 / ramp**2 - t**4 / (2 * ramp**3)), 0.5 * (3 * t**2 / ramp**2 - 2 * t**3 / ramp**3)
    else:
        s, v = 0.5 * (t - ramp / 2), 0.5
    return Reference(position=(s, 0.0), speed=v, heading=0.3 * t, heading_rate=0.3)


def setup():
    """``(robot, controller, q0)``: Krang, the balance controller tracking :func:`drive`, its equilibrium."""
    robot = krang.load()
    controller = BalanceController(robot, krang.POSES["home"], reference=drive, period=PERIOD)
    return robot, controller, controller.equilibrium.q


# -- MuJoCo -------------------------------------------------------------------------------


def _vector(values) -> str:
    return " ".join(f"{float(x):.17g}" for x in values)


def mjcf(robot, integrator: str = "RK4", dt: float = DT) -> str:
    """MJCF text of ``robot`` (a two-wheeled base whose motor mount carries the tree) on a plane.

    The motor mount (the chassis, child of the planar root) is MuJoCo's free body; the wheels hang
    from it, so that its hinges' motors act between the chassis and each wheel as Krang's do.
    """
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    mount = robot.joint_coordinate_ids[robot.pitch_coordinate]
    children: dict[int, list[int]] = {}
    for j in range(2, model.njoints):
        parent = mount if model.parents[j] == 1 and j != mount else model.parents[j]
        if j != mount:
            children.setdefault(parent, []).append(j)
    wheels = set(robot.wheel_joint_ids)
    radius = robot.wheel_radius
    to_mount = model.jointPlacements[mount].inverse()

    def body(j: int, indent: str) -> list[str]:
        placement = model.jointPlacements[j] if j not in wheels else to_mount * model.jointPlacements[j]
        quaternion = pin.Quaternion(placement.rotation)
        axis = np.asarray(data.joints[j].S).reshape(6, -1)[3:, 0]
        lines = [
            f'{indent}<body name="{model.names[j]}" pos="{_vector(placement.translation)}" '
            f'quat="{_vector((quaternion.w, quaternion.x, quaternion.y, quaternion.z))}">',
            f'{indent}  <joint name="{model.names[j]}" type="hinge" axis="{_vector(axis)}" limited="false"/>',
            *_inertial(model.inertias[j], indent + "  "),
        ]
        if j in wheels:
            half = 0.5 * 0.08
            lines.append(
                f'{indent}  <geom type="cylinder" size="{radius:.17g}" fromto="{_vector(-half * axis)} '
                f'{_vector(half * axis)}" contype="1" conaffinity="1"/>'
            )
        for child in children.get(j, []):
            lines += body(child, indent + "  ")
        lines.append(f"{indent}</body>")
        return lines

    B = robot.full_input_matrix
    tendons, motors = [], []
    for k, name in enumerate(robot.torque_names):
        entries = [
            f'<joint joint="{model.names[j]}" coef="{B[model.joints[j].idx_v, k]:.17g}"/>'
            for j in range(2, model.njoints)
            if j != mount and B[model.joints[j].idx_v, k] != 0.0
        ]
        tendons.append(f'    <fixed name="{name}">{"".join(entries)}</fixed>')
        motors.append(f'    <motor name="{name}" tendon="{name}" gear="1"/>')
    lines = [
        f'<mujoco model="{robot.name}">',
        f'  <option timestep="{dt}" integrator="{integrator}" gravity="{_vector(model.gravity.linear)}">',
        '    <flag energy="enable"/>',
        "  </option>",
        '  <default><geom contype="0" conaffinity="0"/></default>',
        "  <worldbody>",
        '    <geom name="ground" type="plane" size="0 0 1" contype="1" conaffinity="1"/>',
        f'    <body name="{model.names[mount]}" pos="0 0 {radius:.17g}">',
        f'      <freejoint name="{model.names[mount]}"/>',
        *_inertial(model.inertias[mount], "      "),
    ]
    for child in children.get(mount, []):
        lines += body(child, "      ")
    lines += ["    </body>", "  </worldbody>", "  <tendon>", *tendons, "  </tendon>", "  <actuator>", *motors]
    lines += ["  </actuator>", "</mujoco>"]
    return "\n".join(lines) + "\n"


def _inertial(inertia: pin.Inertia, indent: str) -> list[str]:
    I = inertia.inertia  # noqa: E741 -- about the centre of mass
    return [
        f'{indent}<inertial pos="{_vector(inertia.lever)}" mass="{inertia.mass:.17g}" '
        f'fullinertia="{_vector((I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]))}"/>'
    ]


class MuJoCoPeer:
    """Krang in MuJoCo under the balance controller: :meth:`run` the manoeuvre."""

    def __init__(self, robot, controller, q0: np.ndarray, integrator: str = "RK4") -> None:
        import mujoco

        self.mujoco = mujoco
        self.robot, self.controller = robot, controller
        self.model = mujoco.MjModel.from_xml_string(mjcf(robot, integrator))
        self.data = mujoco.MjData(self.model)
        pin_model = robot.model
        self.mount = robot.joint_coordinate_ids[robot.pitch_coordinate]
        self.joints = [j for j in range(2, pin_model.njoints) if j != self.mount]
        ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, pin_model.names[j]) for j in self.joints]
        self.qpos = np.array([self.model.jnt_qposadr[i] for i in ids])
        self.dof = np.array([self.model.jnt_dofadr[i] for i in ids])
        # Our q from MuJoCo's angles: single entries, and (cos, sin) pairs.
        single = [k for k, j in enumerate(self.joints) if pin_model.joints[j].nq == 1]
        pair = [k for k, j in enumerate(self.joints) if pin_model.joints[j].nq == 2]
        self.single = (np.array([pin_model.joints[self.joints[k]].idx_q for k in single], dtype=int), self.qpos[single])
        self.pair = (np.array([pin_model.joints[self.joints[k]].idx_q for k in pair], dtype=int), self.qpos[pair])
        tree = [k for k, j in enumerate(self.joints) if j not in set(robot.wheel_joint_ids)]
        self.tree_dof = self.dof[tree]  # speeds 3.. are the tree joints below the mount, in joint order
        self.mount_q = pin_model.joints[self.mount].idx_q
        self.mount_rotation = model_rotation = pin_model.jointPlacements[self.mount].rotation
        # The mount's rotation is Rz(psi) Ry(sign * pitch) R0: the sign of its axis about the axle.
        axis = np.asarray(pin_model.createData().joints[self.mount].S).reshape(6, -1)[3:, 0]
        self.sign = float(np.sign((model_rotation @ axis)[1]))
        self.q = np.zeros(pin_model.nq)
        self.q0 = q0
        self.wheel_bodies = [
            mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, pin_model.names[j]) for j in robot.wheel_joint_ids
        ]

    def reset(self) -> None:
        mujoco, data, q0 = self.mujoco, self.data, self.q0
        mujoco.mj_resetData(self.model, data)
        psi = math.atan2(q0[3], q0[2])
        k = self.mount_q
        pitch = self.sign * math.atan2(q0[k + 1], q0[k])
        rotation = pin.rpy.rpyToMatrix(0.0, 0.0, psi) @ pin.rpy.rpyToMatrix(0.0, pitch, 0.0) @ self.mount_rotation
        quaternion = pin.Quaternion(rotation)
        data.qpos[:7] = (q0[0], q0[1], self.robot.wheel_radius, quaternion.w, quaternion.x, quaternion.y, quaternion.z)
        index, address = self.single
        data.qpos[address] = q0[index]
        index, address = self.pair
        data.qpos[address] = np.arctan2(q0[index + 1], q0[index])
        mujoco.mj_forward(self.model, data)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Our ``(q, u)`` of MuJoCo's state: heading, pitch and forward speed of the chassis, the joints'."""
        data, q = self.data, self.q
        rotation = data.xmat[1].reshape(3, 3)  # the chassis, world axes
        M = rotation @ self.mount_rotation.T  # Rz(psi) Ry(sign * pitch)
        psi = math.atan2(-M[0, 1], M[1, 1])
        c, s = math.cos(psi), math.sin(psi)
        pitch = self.sign * math.atan2(-M[2, 0], c * M[0, 0] + s * M[1, 0])
        q[0], q[1], q[2], q[3] = data.qpos[0], data.qpos[1], c, s
        k = self.mount_q
        q[k], q[k + 1] = math.cos(pitch), math.sin(pitch)
        index, address = self.single
        q[index] = data.qpos[address]
        index, address = self.pair
        angles = data.qpos[address]
        q[index], q[index + 1] = np.cos(angles), np.sin(angles)
        u = np.empty(self.robot.n_speeds)
        u[0] = c * data.qvel[0] + s * data.qvel[1]
        omega = rotation @ data.qvel[3:6]  # the chassis' angular velocity, world axes
        u[1] = omega[2]
        u[2] = self.sign * (-s * omega[0] + c * omega[1])
        u[3:] = data.qvel[self.tree_dof]
        return q, u

    def run(self, duration: float = DURATION, measure: bool = False) -> dict[str, float]:
        """Step the manoeuvre; with ``measure``, also its slip [m] and energy error [J]."""
        mujoco, model, data = self.mujoco, self.model, self.data
        self.reset()
        steps = round(duration / model.opt.timestep)
        hold = round(PERIOD / model.opt.timestep)
        step, controller = mujoco.mj_step, self.controller
        dt = model.opt.timestep
        slip = work = error = 0.0
        energy0 = None
        velocity = np.zeros(6)
        down = np.array([0.0, 0.0, -self.robot.wheel_radius])
        for i in range(steps):
            if i % hold == 0:
                q, u = self.state()
                data.ctrl[:] = controller(i * dt, q, u)
            if measure:
                power = float(data.actuator_force.dot(data.actuator_velocity))
                energy = data.energy[0] + data.energy[1]
                if energy0 is None:
                    energy0 = energy
                error = max(error, abs(energy - energy0 - work))
            step(model, data)
            if measure:
                work += 0.5 * dt * (power + float(data.actuator_force.dot(data.actuator_velocity)))
                for body in self.wheel_bodies:
                    mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, body, velocity, 0)
                    contact = velocity[3:] + np.cross(velocity[:3], down)
                    slip += dt * math.hypot(contact[0], contact[1])
        return {"slip": slip, "energy_error": error}


# -- Pinocchio's KKT loop ------------------------------------------------------------------


class KKTPeer:
    """The full model with the rolling constraint in Pinocchio's KKT ``forwardDynamics``, plain RK4."""

    def __init__(self, robot, controller, q0: np.ndarray) -> None:
        self.robot, self.controller, self.q0 = robot, controller, q0
        self.model = robot.model
        self.data = self.model.createData()
        S = robot.core.speed_map(q0)
        self.G = np.ascontiguousarray(scipy.linalg.null_space(S.T).T)  # G S = 0: the rolling rows
        self.gamma = np.zeros(len(self.G))
        self.speeds = np.linalg.pinv(S)  # u of a v on the constraint manifold
        self.B = robot.full_input_matrix
        self.S = S

    def run(self, duration: float = DURATION, measure: bool = False) -> dict[str, float]:
        model, data, G, gamma = self.model, self.data, self.G, self.gamma
        forward, integrate = pin.forwardDynamics, pin.integrate
        q, v = self.q0.copy(), np.zeros(model.nv)
        steps, hold, dt = round(duration / DT), round(PERIOD / DT), DT
        tau = np.zeros(model.nv)
        slip = work = error = 0.0
        energy0 = None
        for i in range(steps):
            if i % hold == 0:
                tau = self.B.dot(self.controller(i * dt, q, self.speeds.dot(v)))
            if measure:
                energy = pin.computeKineticEnergy(model, data, q, v) + pin.computePotentialEnergy(model, data, q)
                energy0 = energy if energy0 is None else energy0
                error = max(error, abs(energy - energy0 - work))
                slip += dt * _slip_rate(self.robot, data, q, v)
                power0 = tau.dot(v)
            a1 = forward(model, data, q, v, tau, G, gamma).copy()
            q2, v2 = integrate(model, q, 0.5 * dt * v), v + 0.5 * dt * a1
            a2 = forward(model, data, q2, v2, tau, G, gamma).copy()
            q3, v3 = integrate(model, q, 0.5 * dt * v2), v + 0.5 * dt * a2
            a3 = forward(model, data, q3, v3, tau, G, gamma).copy()
            q4, v4 = integrate(model, q, dt * v3), v + dt * a3
            a4 = forward(model, data, q4, v4, tau, G, gamma).copy()
            q = integrate(model, q, dt / 6 * (v + 2 * v2 + 2 * v3 + v4))
            v = v + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
            if measure:
                work += 0.5 * dt * (power0 + tau.dot(v))
        return {"slip": slip, "energy_error": error}


def _slip_rate(robot, data, q: np.ndarray, v: np.ndarray) -> float:
    """Sum over the wheels of their contact points' speed over the ground [m/s] (lowest rim point)."""
    model = robot.model
    pin.forwardKinematics(model, data, q, v)
    down = np.array([0.0, 0.0, -robot.wheel_radius])
    total = 0.0
    for j in robot.wheel_joint_ids:
        velocity = pin.getVelocity(model, data, j, pin.LOCAL_WORLD_ALIGNED)
        contact = velocity.linear + np.cross(velocity.angular, down)
        total += math.hypot(contact[0], contact[1])
    return total


def ours(robot, controller, q0: np.ndarray, dt: float | None = DT, duration: float = DURATION, measure: bool = False):
    """Our run of the manoeuvre (``simulate``, RK4 at ``dt``); with ``measure``, its slip and energy error."""
    result = simulate(robot, q0, duration=duration, dt=dt, controller=controller, control_period=PERIOD, progress=False)
    if not measure:
        return result
    data = robot.model.createData()
    step = np.diff(result.t)
    rates = [_slip_rate(robot, data, q, robot.velocity(q, u)) for q, u in zip(result.q, result.u, strict=True)]
    slip = float(np.sum(0.5 * step * (np.array(rates[1:]) + np.array(rates[:-1]))))
    energy = result.kinetic + result.potential
    error = float(np.abs(energy - energy[0] - result.work_actuators - result.work_external).max())
    return {"slip": slip, "energy_error": error}


def accuracy() -> dict[str, dict[str, float]]:
    """Slip [m] and energy error [J] of every peer over the manoeuvre."""
    robot, controller, q0 = setup()
    return {
        "ours RK4 1 ms": ours(robot, controller, q0, DT, measure=True),
        "ours RK4 2 ms (dt=None)": ours(robot, controller, q0, None, measure=True),
        "MuJoCo RK4 1 ms": MuJoCoPeer(robot, controller, q0, "RK4").run(measure=True),
        "MuJoCo implicitfast 1 ms": MuJoCoPeer(robot, controller, q0, "implicitfast").run(measure=True),
        "Pinocchio KKT RK4 1 ms": KKTPeer(robot, controller, q0).run(measure=True),
    }


def costs(rounds: int = 5, duration: float = 0.5) -> dict[str, float]:
    """Median wall time per simulated ms [us] of every peer, in interleaved rounds of ``duration`` runs."""
    robot, controller, q0 = setup()
    runs = {
        "ours RK4 1 ms": lambda: ours(robot, controller, q0, DT, duration),
        "ours RK4 2 ms (dt=None)": lambda: ours(robot, controller, q0, None, duration),
        "MuJoCo RK4 1 ms": lambda: MuJoCoPeer(robot, controller, q0, "RK4").run(duration),
        "MuJoCo implicitfast 1 ms": lambda: MuJoCoPeer(robot, controller, q0, "implicitfast").run(duration),
        "Pinocchio KKT RK4 1 ms": lambda: KKTPeer(robot, controller, q0).run(duration),
    }
    times: dict[str, list[float]] = {name: [] for name in runs}
    order = np.random.default_rng(0)
    for _ in range(rounds):
        for index in order.permutation(len(runs)):
            name = list(runs)[index]
            start = time.perf_counter()
            runs[name]()
            times[name].append((time.perf_counter() - start) / (duration * 1e3) * 1e6)
    return {name: float(np.median(values)) for name, values in times.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mjcf", type=Path, help="write the MJCF (RK4) here and stop")
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args(argv)
    if args.mjcf:
        robot = krang.load()
        args.mjcf.write_text(mjcf(robot))
        print(f"wrote {args.mjcf}")
        return 0
    measured = accuracy()
    cost = costs(args.rounds)
    print(f"{'':28s} {'us per sim. ms':>15s} {'slip [m]':>11s} {'energy error [J]':>17s}")
    for name, values in measured.items():
        print(f"{name:28s} {cost[name]:15.1f} {values['slip']:11.3g} {values['energy_error']:17.3g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
