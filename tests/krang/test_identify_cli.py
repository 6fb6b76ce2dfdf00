"""``krang-dyn identify``: a log of a plant the command is not told, its outputs, bad options."""

import numpy as np

import krang_dyn
from krang.cli import main
from tests.identification.conftest import perturbed, relative
from tests.identification.test_estimate import state_log
from tests.third_party import ROBOTS, robot_path


def test_identify_writes_parameters_urdf_and_plots(tmp_path, capsys):
    path = robot_path("tiago")
    tiago = krang_dyn.load_robot(path, ROBOTS["tiago"].wheel_joints)
    plant = perturbed(tiago, np.random.default_rng(0))
    log = state_log(plant, 100, 1)
    np.savez(tmp_path / "log.npz", t=log.t, q=log.q, u=log.u, tau=log.tau, udot=log.udot)
    status = main(
        [
            "identify",
            str(tmp_path / "log.npz"),
            "--robot",
            str(path),
            "--wheels",
            *ROBOTS["tiago"].wheel_joints,
            "--output",
            str(tmp_path / "out"),
            "--stride",
            "1",
        ]
    )
    assert status == 0
    out = tmp_path / "out"
    for name in ("parameters.npz", "identified.urdf", "report.txt", "torques.png", "residuals.png"):
        assert (out / name).is_file(), name
    with np.load(out / "parameters.npz") as saved:
        K = saved["K"]
        assert relative(saved["beta"], K @ plant.dynamic_parameters()) < 1e-6
    loaded = krang_dyn.load_robot(out / "identified.urdf", ROBOTS["tiago"].wheel_joints)
    assert relative(K @ loaded.dynamic_parameters(), K @ plant.dynamic_parameters()) < 1e-6
    assert "can be identified" in (out / "report.txt").read_text()


def test_identify_refuses_a_missing_log(tmp_path, capsys):
    assert main(["identify", str(tmp_path / "nothing.npz"), "--output", str(tmp_path / "out")]) == 2
    assert "log" in capsys.readouterr().err


def test_identify_refuses_filter_options_without_the_filter(tmp_path, capsys):
    """``--window`` and ``--order`` shape the Savitzky-Golay filter only: alone they are refused, by name."""
    for option in ("--window", "--order"):
        assert main(["identify", str(tmp_path / "log.npz"), option, "11", "--output", str(tmp_path / "out")]) == 2
        err = capsys.readouterr().err
        assert option in err and "--savgol" in err
