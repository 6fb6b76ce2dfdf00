"""Krang at its home pose, the robot most of the planning tests plan on."""

import pytest

import krang
from krang_dyn import find_equilibrium


@pytest.fixture(scope="module")
def robot():
    return krang.load()


@pytest.fixture(scope="module")
def q0(robot):
    """Krang balanced at ``krang.POSES["home"]``."""
    return find_equilibrium(robot, krang.POSES["home"]).q
