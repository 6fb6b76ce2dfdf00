"""Write docs/balance.md: the whole-body linearization of Krang against an idealized lumped pendulum.

Every figure on the page is computed here, now; nothing is typed by hand; the plot
(``docs/balance/modes.png``) is drawn from the same rows.
``tests/package/test_generated_pages.py`` fails when the committed page differs from
what this script writes.  Run ``python scripts/write_balance_page.py``
(``--check`` exits 1 instead of writing when the page is stale).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import krang
from krang.demo import REACH
from krang_dyn.analysis.equilibrium import find_equilibrium
from krang_dyn.analysis.linearization import (
    LinearModel,
    lumped_pendulum,
    pd_held_model,
    wheel_state_model,
    wheel_states_of_full,
)
from krang_dyn.control.gains import DEFAULT_STATE_SCALES, DEFAULT_TORQUE_SCALE, joint_gains, wheel_lqr
from krang_dyn.model.robot import WheeledRobot

PAGE = Path(__file__).resolve().parents[1] / "docs" / "balance.md"
FIGURE = PAGE.with_suffix("") / "modes.png"
JOINT_FREQUENCY = 20.0  # [rad/s], joint_gains' default


@dataclass(frozen=True)
class Row:
    """The compared figures at one pose (see the page's table for what each is)."""

    pose: str
    pitch: float
    moment: float
    inertia: float
    rate_lumped: float
    rate_locked: float
    rate_held: float
    gain_lumped: float
    gain_locked: float
    gain_difference: float
    coupling: float
    closed_lumped: float
    closed_locked: float


def _unstable_rate(model: LinearModel) -> float:
    return float(model.eigenvalues()[0].real)


def _closed_loop_rate(robot: WheeledRobot, held: LinearModel, gain: np.ndarray) -> float:
    """Largest real part of the PD-held plant's eigenvalues under wheel torques ``-gain @ (wheel states)``."""
    selection = np.zeros((6, held.A.shape[0]))
    selection[np.arange(6), wheel_states_of_full(robot)] = 1.0
    return float(np.linalg.eigvals(held.A - held.B @ gain @ selection).real.max())


def measure(robot: WheeledRobot, name: str, pose: dict[str, float]) -> Row:
    """The figures of one pose."""
    eq = find_equilibrium(robot, pose)
    pendulum = lumped_pendulum(robot, eq)
    lumped, locked = pendulum.linear_model(), wheel_state_model(robot, eq)
    held = pd_held_model(robot, eq, joint_gains(robot, eq.q, frequency=JOINT_FREQUENCY))
    gain_lumped, gain_locked = wheel_lqr(lumped).gain, wheel_lqr(locked).gain
    pitch = locked.state_names.index("pitch")
    return Row(
        pose=name,
        pitch=eq.pitch,
        moment=pendulum.body_mass * pendulum.com_distance,
        inertia=pendulum.pitch_inertia,
        rate_lumped=_unstable_rate(lumped),
        rate_locked=_unstable_rate(locked),
        rate_held=_unstable_rate(held),
        gain_lumped=float(gain_lumped[0, pitch]),
        gain_locked=float(gain_locked[0, pitch]),
        gain_difference=float(np.abs(gain_lumped - gain_locked).max() / np.abs(gain_locked).max()),
        coupling=float(locked.A[locked.state_names.index("psidot"), pitch]),
        closed_lumped=_closed_loop_rate(robot, held, gain_lumped),
        closed_locked=_closed_loop_rate(robot, held, gain_locked),
    )


def poses() -> dict[str, dict[str, float]]:
    """Krang's named poses, then the demo's right-arm reach from ``home``."""
    chosen = {name: dict(krang.POSES[name]) for name in krang.POSES}
    chosen["home + right reach"] = {**krang.POSES["home"], **REACH}
    return chosen


def _percent(value: float) -> str:
    return f"{100 * value:.2g} %"


def render(rows: list[Row], n_states: int) -> str:
    """The page's Markdown; ``n_states`` is the size of the PD-held (full-state) model."""
    table = [
        "| pose | pitch_eq [rad] | M l [kg m] | I [kg m²] | λ lumped [1/s] | λ locked | λ PD-held "
        "| K pitch, lumped [N m/rad] | K pitch, locked | max rel. ΔK | ψ̈/pitch, locked [1/s²] "
        "| max Re(eig), PD-held plant, lumped K [1/s] | same, locked K |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        table.append(
            f"| {r.pose} | {r.pitch:.4f} | {r.moment:.2f} | {r.inertia:.2f} | {r.rate_lumped:.4f} | "
            f"{r.rate_locked:.4f} | {r.rate_held:.4f} | {r.gain_lumped:.1f} | {r.gain_locked:.1f} | "
            f"{r.gain_difference:.2e} | {r.coupling:.2e} | {r.closed_lumped:.3f} | {r.closed_locked:.3f} |"
        )
    by_name = {r.pose: r for r in rows}
    home, reach = by_name["home"], by_name["home + right reach"]
    named = [r for r in rows if r.pose in krang.POSES]
    lumped_vs_locked = max(abs(r.rate_locked - r.rate_lumped) / r.rate_locked for r in named)
    held_faster = [(r.rate_held - r.rate_locked) / r.rate_locked for r in rows]
    coupling_named = [abs(r.coupling) for r in named]
    gains = [r.gain_difference for r in rows]
    closed = [min(r.closed_lumped, r.closed_locked) for r in rows] + [
        max(r.closed_lumped, r.closed_locked) for r in rows
    ]
    closed_gap = max(abs(r.closed_lumped - r.closed_locked) for r in rows)
    stable = "is stable" if max(closed) < 0 else "is **not** stable at every pose"
    scales = DEFAULT_STATE_SCALES
    return f"""# Balance: the whole-body linearization against an idealized lumped pendulum

<!-- Written by scripts/write_balance_page.py, checked by tests/package/test_generated_pages.py: do not edit. -->

Every figure below is computed by `scripts/write_balance_page.py` from
`krang_dyn.analysis.equilibrium`, `krang_dyn.analysis.linearization` and `krang_dyn.control.gains`,
at Krang's named poses and the demo's right-arm reach from `home`. Each model is linearized about
the pose's equilibrium, the pitch at which the total centre of mass sits over the axle
(`find_equilibrium`).

## What was compared

* **lumped**: an *idealized* wheeled inverted pendulum built from this package's own model
  (`lumped_pendulum(robot, eq).linear_model()`): the whole tree carried by the pitch joint
  becomes one rigid body with the same mass `M`, the same height `l` of its centre of mass above
  the axle and the same pitch inertia `I` about the axle, on the wheels' rolling mass `m` and spin
  inertia `I_w`; its (1,1) mass entry is `M + m + I_w/R²`, and the heading is decoupled
  (`I_z ψ̈ = L (τ_R − τ_L)/(2R)`). This is a textbook model, **not the lab's own linearization**,
  which is a different lumped model (a wheeled pendulum in the centre-of-mass angle and the wheel
  angle, with one wheel's mass lumped with the whole body, rotor inertia and wheel damping); that
  model is not compared here.
* **locked**: the whole-body model of this package with every joint locked, states
  `(s, ψ, pitch, ẋ, ψ̇, pitch rate)`, inputs the wheel torques (`wheel_state_model`).
* **PD-held**: the full {n_states}-state whole-body linearization with the joints under the
  controller's PD and gravity compensation (`pd_held_model`, gains `A_jj ω²`, `2 ζ ω A_jj` with
  ω = {JOINT_FREQUENCY:g} rad/s, ζ = 1): the plant the wheel-state LQR acts on.

LQR weights: Bryson's rule with `DEFAULT_STATE_SCALES` = ({scales[0]:g} m, {scales[1]:g} rad,
{scales[2]:g} rad, {scales[3]:g} m/s, {scales[4]:g} rad/s, {scales[5]:g} rad/s) and
{DEFAULT_TORQUE_SCALE:g} N m per wheel.

{chr(10).join(table)}

![the pitch mode and the closed loop at each pose, for the three models](balance/modes.png)

λ is the unstable pitch-mode eigenvalue; "max rel. ΔK" is max |K_lumped − K_locked| / max |K_locked|
over the whole 2×6 gain; "ψ̈/pitch" is the heading acceleration per radian of pitch in the locked
model; the last two columns are the slowest closed-loop mode of the PD-held plant under each gain.

## Where they differ

* **Pitch mode.** At the named poses the lumped and locked λ differ by at most
  {_percent(lumped_vs_locked)}; with the right arm reached forward, by
  {_percent(abs(reach.rate_locked - reach.rate_lumped) / reach.rate_locked)}
  ({reach.rate_lumped:.4f} lumped, {reach.rate_locked:.4f} locked).
* **Heading–pitch coupling.** The lumped model has none. In the whole-body model the lateral
  offset of the centre of mass and the products of inertia couple pitch into heading
  acceleration: at most {max(coupling_named):.2g} 1/s² at the named poses, {reach.coupling:.3g} 1/s²
  with the right arm reached forward.
* **Joint compliance.** With the joints PD-held instead of locked the pitch mode is
  {_percent(min(held_faster))} to {_percent(max(held_faster))} faster (λ {home.rate_held:.4f} against
  {home.rate_locked:.4f} at `home`).
* **Gains.** The lumped and locked LQR gains differ by {_percent(min(gains))} to {_percent(max(gains))}
  (largest entry). Under either, the PD-held whole body {stable}, its slowest mode between
  {min(closed):.3f} and {max(closed):.3f} 1/s, the two gains' modes within {closed_gap:.1e} 1/s of each other.

So, for balance alone at these poses and joint gains, the idealized lumped pendulum gives gains
within {_percent(max(gains))} of the locked whole-body model's. The whole-body model adds the
heading coupling of asymmetric poses, the effect of soft joint servos, and a full-state controller
(`krang_dyn.FullStateController`), which a lumped model cannot give.

Reproduce: `python scripts/write_balance_page.py` (or `make pages`).
"""


def plot(rows: list[Row], path: Path) -> Path:
    """Draw the rows' pitch modes (left) and the closed loops' slowest modes (right) into ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    poses = np.arange(len(rows))
    fig, (modes, closed) = plt.subplots(1, 2, figsize=(10, 3.6))
    for shift, label, values in (
        (-0.25, "lumped", [r.rate_lumped for r in rows]),
        (0.0, "locked", [r.rate_locked for r in rows]),
        (0.25, "PD-held", [r.rate_held for r in rows]),
    ):
        modes.bar(poses + shift, values, width=0.25, label=label)
    modes.set_ylim(0.95 * min(r.rate_locked for r in rows), 1.02 * max(r.rate_held for r in rows))
    modes.set_ylabel("unstable pitch mode λ [1/s]")
    modes.legend(fontsize=8)
    for shift, label, values in (
        (-0.15, "lumped K", [r.closed_lumped for r in rows]),
        (0.15, "locked K", [r.closed_locked for r in rows]),
    ):
        closed.bar(poses + shift, values, width=0.3, label=label)
    closed.set_ylabel("slowest closed-loop mode, PD-held [1/s]")
    closed.legend(fontsize=8)
    for ax in (modes, closed):
        ax.set_xticks(poses, [r.pose for r in rows], rotation=20, fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    """Write the page and its plot, or with ``--check`` report whether the page is current."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if the page differs instead of writing")
    args = parser.parse_args(argv)
    robot = krang.load()
    rows = [measure(robot, name, pose) for name, pose in poses().items()]
    text = render(rows, 2 * robot.n_speeds)
    if args.check:
        current = PAGE.read_text(encoding="utf-8") if PAGE.is_file() else ""
        if current != text:
            print(f"{PAGE} is stale: run python scripts/write_balance_page.py", file=sys.stderr)
            return 1
        return 0
    PAGE.write_text(text, encoding="utf-8")
    print(f"wrote {PAGE} and {plot(rows, FIGURE)}")
    return 0


def page() -> str:
    """The page as this code computes it now."""
    robot = krang.load()
    return render([measure(robot, name, pose) for name, pose in poses().items()], 2 * robot.n_speeds)


if __name__ == "__main__":
    sys.exit(main())
