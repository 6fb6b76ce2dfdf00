"""Upkie's reduced forward dynamics (krang_dyn.model.rolling_contacts) against ``pin.aba`` on its own model.

``pin.aba`` on Upkie's free-flyer model is the floor: it solves the unconstrained
tree, our ``forward_dynamics`` adds the rolling contacts (their Jacobians and
drift, the speed map, ``S^T M S`` and the set-aside row).  Run alone for the
ratio, measured interleaved in one process (median of per-round ratios):
``python benchmarks/bench_legged.py``; as pytest-benchmark:
``python -m pytest benchmarks/bench_legged.py -o python_files='bench_*.py'``.
"""

from __future__ import annotations

import random
import time

import numpy as np
import pinocchio as pin
import pytest
import upkie_description

from krang_dyn.model.rolling_contacts import load_wheel_legged

CROUCH = {"left_hip": 0.6, "left_knee": -1.2, "right_hip": -0.6, "right_knee": 1.2}


def workloads() -> dict:
    robot = load_wheel_legged(upkie_description.URDF_PATH, ("left_wheel", "right_wheel"), stance=CROUCH)
    rng = np.random.default_rng(0)
    q = robot.on_ground(robot.configuration({"left_hip": 0.5, "left_knee": -1.1, "right_hip": -0.7,
                                             "right_knee": 1.3, "pitch": 0.05}))
    u = robot.admissible_speeds(q, rng.standard_normal(robot.n_speeds))
    tau = rng.uniform(-1, 1, robot.n_torques)
    v = robot.velocity(q, u)
    tau_full = robot.joint_input_matrix @ tau
    model, data = robot.model, robot.model.createData()
    states = [(q, u + 1e-9 * k) for k in range(2)]  # alternate two states so no cache serves a repeat
    counter = iter(range(10**12))

    def ours():
        q_k, u_k = states[next(counter) % 2]
        return robot.forward_dynamics(q_k, u_k, tau)

    def floor():
        return pin.aba(model, data, q, v, tau_full)

    return {"upkie_forward_dynamics": ours, "pin_aba_upkie": floor}


WORKLOADS = workloads()


@pytest.mark.parametrize("name", sorted(WORKLOADS))
def test_legged(benchmark, name: str) -> None:
    benchmark.group = "Upkie forward dynamics vs aba"
    benchmark(WORKLOADS[name])


def ratio(rounds: int = 30, batch: int = 200) -> tuple[float, dict[str, float]]:
    """Median over rounds of time(ours) / time(pin.aba), each round timing both in a shuffled order."""
    names = list(WORKLOADS)
    ratios, times = [], {name: [] for name in names}
    for _ in range(rounds):
        random.shuffle(names)
        per_call = {}
        for name in names:
            call = WORKLOADS[name]
            start = time.perf_counter()
            for _ in range(batch):
                call()
            per_call[name] = (time.perf_counter() - start) / batch
            times[name].append(per_call[name])
        ratios.append(per_call["upkie_forward_dynamics"] / per_call["pin_aba_upkie"])
    return float(np.median(ratios)), {name: float(np.median(t)) * 1e6 for name, t in times.items()}


if __name__ == "__main__":
    value, medians = ratio()
    for name, microseconds in medians.items():
        print(f"{name}: {microseconds:.1f} us per call")
    print(f"Upkie forward dynamics / pin.aba: {value:.1f}")
