"""Sweeps (krang_dyn.sweep): spaces, sensors, verdicts, and runs on a local Dask cluster.

The Dask tests compare against :func:`run_serial`, the same runs computed one
after the other in this process: a sweep on two worker processes, one whose
worker is killed mid-way, and one interrupted and resumed must all give that
table, bit for bit; so must a sweep whose workers all died (it stops at its deadline naming
the missing runs) once resumed, and one resumed over a damaged shard.  Runs are short (0.5 s simulated) with sensor noise, so
that a run's seed changes its numbers (checked: otherwise equal tables would
prove nothing about seeds).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

import krang
from krang.sweeps import push_recovery
from krang_dyn.errors import InvalidInputError, InvalidTypeError, SweepIncompleteError
from krang_dyn.sim.simulate import simulate
from krang_dyn.sweep.disturbances import Push
from krang_dyn.sweep.results import ResultStore
from krang_dyn.sweep.runner import describe, rerun, run_serial, run_sweep
from krang_dyn.sweep.scenario import evaluate
from krang_dyn.sweep.sensors import Sensed
from krang_dyn.sweep.space import Choice, Grid, Normal, RandomSpace, Uniform
from krang_dyn.sweep.verdict import balance_verdict, failure_verdict
from krang_dyn.sweep.watch import RunStopped, Watchdog
from tests import sweep_faults

distributed = pytest.importorskip("distributed")

SCENARIO = push_recovery(duration=0.5)
SPACE = Grid(
    {
        "push_force": [0.0, 250.0],
        "push_direction": [0.0, math.pi / 2],
        "push_start": [0.1],
        "push_duration": [0.1],
        "pitch_noise": [0.0, 0.002],
        "drive_distance": [0.0],
    },
    seed=7,
)


def assert_same_bits(table: pd.DataFrame, reference: pd.DataFrame) -> None:
    """Same columns, same dtypes, and every value identical to the last bit (NaN where NaN)."""
    assert list(table.columns) == list(reference.columns)
    for column in reference.columns:
        a, b = table[column].to_numpy(), reference[column].to_numpy()
        assert a.dtype == b.dtype, column
        if a.dtype == np.float64:
            assert np.array_equal(a.view(np.uint64), b.view(np.uint64)), column
        else:
            assert np.array_equal(a, b), column


@pytest.fixture(scope="module")
def serial() -> pd.DataFrame:
    return run_serial(SCENARIO, SPACE)


@pytest.fixture(scope="module")
def client():
    with (
        distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster,
        distributed.Client(cluster) as client,
    ):
        yield client


# -- spaces ----------------------------------------------------------------------------------------


def test_grid_is_every_combination_last_fastest_with_distinct_seeds():
    grid = Grid({"a": [1.0, 2.0], "b": [0, 1, 2]}, seed=3)
    runs = grid.runs()
    assert len(grid) == 6 and [r.run for r in runs] == list(range(6))
    assert [tuple(r.params.values()) for r in runs] == [(1.0, 0), (1.0, 1), (1.0, 2), (2.0, 0), (2.0, 1), (2.0, 2)]
    assert isinstance(runs[1].params["b"], int)
    assert len({r.seed for r in runs}) == 6
    assert grid.runs() == runs  # the same space, the same runs
    assert [r.seed for r in Grid({"a": [1.0, 2.0], "b": [0, 1, 2]}, seed=4).runs()] != [r.seed for r in runs]


def test_random_space_is_seeded_and_its_prefix_is_the_smaller_space():
    distributions = {"m": Uniform(0.0, 10.0), "e": Normal(0.0, 0.01), "k": Choice((0, 1, 2)), "fixed": 0.5}
    runs = RandomSpace(distributions, n=50, seed=1).runs()
    assert runs == RandomSpace(distributions, n=50, seed=1).runs()
    assert runs[:20] == RandomSpace(distributions, n=20, seed=1).runs()
    assert runs != RandomSpace(distributions, n=50, seed=2).runs()
    m = np.array([r.params["m"] for r in runs])
    assert ((0 <= m) & (m < 10)).all() and m.std() > 1
    assert {r.params["k"] for r in runs} == {0, 1, 2} and all(r.params["fixed"] == 0.5 for r in runs)


def test_bad_spaces_and_parameters_are_named_errors(tmp_path):
    with pytest.raises(InvalidInputError) as error:
        Uniform(1.0, 0.0)
    assert error.value.argument == "high"
    with pytest.raises(InvalidInputError) as error:
        Normal(0.0, -1.0)
    assert error.value.argument == "std"
    with pytest.raises(InvalidInputError) as error:
        Grid({"a": []})
    assert error.value.argument == "values['a']"
    with pytest.raises(InvalidTypeError):
        Grid({"a": "12"})
    with pytest.raises(InvalidInputError) as error:
        RandomSpace({"a": Uniform(0, 1)}, n=0)
    assert error.value.argument == "n"
    with pytest.raises(InvalidInputError) as error:
        evaluate(SCENARIO, {"push_forse": 10.0}, 0)
    assert error.value.argument == "params" and error.value.got == ["push_forse"]
    ResultStore(tmp_path, describe(SCENARIO, SPACE))
    with pytest.raises(InvalidInputError) as error:  # a folder of another sweep is not mixed in
        ResultStore(tmp_path, describe(SCENARIO, Grid({"push_force": [1.0]})))
    assert error.value.argument == "results_dir"


# -- the pieces of a run -----------------------------------------------------------------------------


def test_push_is_its_force_over_its_interval():
    push = Push(100.0, math.pi / 2, 0.5, 0.2)
    assert np.allclose(push(0.6), [0.0, 100.0, 0, 0, 0, 0]) and not push(0.49).any() and not push(0.7).any()
    assert push.impulse == pytest.approx(20.0)
    with pytest.raises(InvalidInputError) as error:
        Push(-1.0, 0.0, 0.0, 0.1)
    assert error.value.argument == "force"


def test_the_plant_carries_its_payload_and_com_error_where_asked(robot):
    import pinocchio as pin

    from krang.sweeps import DEFAULTS, plant

    q = robot.configuration(krang.POSES["home"])
    mass = pin.computeTotalMass(robot.model)
    com = pin.centerOfMass(robot.model, robot.data, q).copy()
    pin.forwardKinematics(robot.model, robot.data, q)
    torso = robot.data.oMi[robot.model.getJointId("torso_joint")].translation.copy()
    loaded = plant({**DEFAULTS, "payload_mass": 12.0, "payload_height": 0.4, "payload_forward": 0.1})
    payload = torso + np.array([0.1, 0.0, 0.4])
    assert pin.computeTotalMass(loaded.model) == pytest.approx(mass + 12.0)
    assert np.allclose(
        pin.centerOfMass(loaded.model, loaded.data, q), (mass * com + 12.0 * payload) / (mass + 12.0), atol=1e-12
    )
    base_mass = robot.model.inertias[robot.model.getJointId("base_joint")].mass
    shifted = plant({**DEFAULTS, "com_error": 0.02})
    assert np.allclose(
        pin.centerOfMass(shifted.model, shifted.data, q) - com, [0.02 * base_mass / mass, 0, 0], atol=1e-12
    )
    # The speed model follows (rebuilt): the loaded robot's gravity term is not the nominal one.
    assert not np.allclose(loaded.gravity(q), robot.gravity(q))


class Recorder:
    def __init__(self):
        self.seen = []

    def __call__(self, t, q, u):
        self.seen.append((q.copy(), u.copy()))
        return np.zeros(18)


def test_sensed_state_is_the_state_delay_calls_ago(robot):
    rng = np.random.default_rng(0)
    states = [
        (robot.configuration({"q_imu": 0.01 * k, "q_w": 0.1}), np.full(robot.n_speeds, float(k))) for k in range(6)
    ]
    inner = Recorder()
    sensed = Sensed(inner, robot, 2, np.zeros(robot.model.nv), np.zeros(robot.n_speeds), rng)
    for k, (q, u) in enumerate(states):
        sensed(0.001 * k, q, u)
    expected = [states[0], states[0], states[0], states[1], states[2], states[3]]
    for (q_seen, u_seen), (q, u) in zip(inner.seen, expected):
        assert np.array_equal(q_seen, q) and np.array_equal(u_seen, u)
    with pytest.raises(InvalidInputError) as error:
        Sensed(inner, robot, -1, np.zeros(robot.model.nv), np.zeros(robot.n_speeds), rng)
    assert error.value.argument == "delay"


def test_sensor_noise_has_the_asked_spread_on_the_asked_coordinates_only(robot):
    q = robot.configuration({"q_imu": 0.05, "q_w": 0.1})
    u = np.zeros(robot.n_speeds)
    q_noise = np.zeros(robot.model.nv)
    q_noise[robot.model.joints[robot.model.getJointId("base_joint")].idx_v] = 0.01
    u_noise = np.zeros(robot.n_speeds)
    u_noise[robot.unactuated_speed] = 0.1
    inner = Recorder()
    sensed = Sensed(inner, robot, 0, q_noise, u_noise, np.random.default_rng(1))
    for _ in range(2000):
        sensed(0.0, q, u)
    pitch = np.array([robot.coordinates(q_seen)["q_imu"] for q_seen, _ in inner.seen]) - 0.05
    rate = np.array([u_seen for _, u_seen in inner.seen])
    assert pitch.std() == pytest.approx(0.01, rel=0.05) and abs(pitch.mean()) < 0.001
    assert rate[:, robot.unactuated_speed].std() == pytest.approx(0.1, rel=0.05)
    others = np.delete(rate, robot.unactuated_speed, axis=1)
    assert not others.any()
    waist = np.array([robot.coordinates(q_seen)["q_w"] for q_seen, _ in inner.seen])
    assert np.allclose(waist, 0.1, atol=1e-12)


def _balance_run(robot):
    from krang_dyn.control.balance import BalanceController

    control = BalanceController(robot, krang.POSES["home"])
    push = Push(150.0, 0.0, 0.1, 0.1)
    result = simulate(
        robot,
        control.equilibrium.q,
        duration=1.0,
        controller=control,
        control_period=2e-3,
        wrenches={"torso": push},
        progress=False,
    )
    return result, control.equilibrium.pitch


def test_verdict_of_a_recovered_push_and_of_the_same_run_doctored(robot):
    result, upright = _balance_run(robot)
    verdict = balance_verdict(result, robot, upright_pitch=upright, start=0.1, end=0.2, tolerance=0.05)
    error = np.abs(result.coordinate("q_imu") - upright)
    assert verdict["recovered"] and not (verdict["fallen"] or verdict["lift_off"] or verdict["slip"])
    assert verdict["peak_pitch"] == error.max() > 0.05
    last_outside = result.t[np.flatnonzero(error > 0.05)[-1]]
    assert verdict["settling_time"] == pytest.approx(last_outside + 1e-3 - 0.2)
    # Energy: the same integral from the power the joints receive, sample by sample.
    power = [
        sum(abs(tau_i * w_i) for tau_i, w_i in zip(tau, robot.input_matrix(robot.configuration()).T @ u))
        for tau, u in zip(result.tau, result.u)
    ]
    assert verdict["energy"] == pytest.approx(np.trapezoid(power, result.t), rel=1e-12)
    # A wheel losing the ground, a slip, a tighter band: each must show.
    result.normal[400, 1] = -1.0
    result.friction_ratio[300, 0] = 0.9
    doctored = balance_verdict(result, robot, upright_pitch=upright, start=0.1, end=0.2, tolerance=0.05)
    assert doctored["lift_off_time"] == pytest.approx(0.4) and doctored["slip_time"] == pytest.approx(0.3)
    assert not doctored["recovered"]
    never = balance_verdict(result, robot, upright_pitch=upright + 0.1, start=0.1, end=0.2, tolerance=0.05)
    assert math.isnan(never["settling_time"]) and not never["recovered"]


def test_watchdog_stops_a_fall_and_the_failure_verdict_says_so(robot):
    inner = Recorder()
    watch = Watchdog(inner, robot, upright_pitch=0.0, fall_angle=0.5)
    u = np.zeros(robot.n_speeds)
    watch(0.0, robot.configuration({"q_imu": 0.4}), u)
    with pytest.raises(RunStopped) as stop:
        watch(0.3, robot.configuration({"q_imu": -0.6}), u)
    verdict = failure_verdict(stop.value)
    assert verdict["fallen"] and verdict["fall_time"] == 0.3 and not verdict["diverged"]
    with pytest.raises(RunStopped) as stop:
        watch(0.4, robot.configuration({}), np.full(robot.n_speeds, 60.0))
    assert stop.value.reason == "diverged" and failure_verdict(stop.value)["diverged_time"] == 0.4


# -- on Dask ---------------------------------------------------------------------------------------------


def test_the_serial_reference_depends_on_the_seeds(serial):
    other = run_serial(SCENARIO, Grid(SPACE.values, seed=8))
    noisy = serial["pitch_noise"] > 0
    assert (other.loc[noisy, "peak_pitch"] != serial.loc[noisy, "peak_pitch"]).all()
    assert (other.loc[~noisy, "peak_pitch"] == serial.loc[~noisy, "peak_pitch"]).all()
    assert serial["recovered"].any() and len(serial) == len(SPACE)


def test_sweep_on_a_local_cluster_of_two_processes_equals_the_serial_run(tmp_path, serial):
    table = run_sweep(SCENARIO, SPACE, tmp_path, n_workers=2)
    assert_same_bits(table, serial)
    assert_same_bits(pd.read_parquet(tmp_path / "results.parquet"), serial)
    assert len(list((tmp_path / "shards").glob("*.parquet"))) == len(SPACE)


def test_a_killed_worker_loses_nothing(tmp_path, serial, client):
    before = client.run(os.getpid)
    killed = []

    def kill_one(row):
        if not killed:
            pid = next(iter(before.values()))
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    table = run_sweep(SCENARIO, SPACE, tmp_path, client=client, on_stored=kill_one)
    assert_same_bits(table, serial)
    deadline = time.monotonic() + 30
    while len(client.scheduler_info()["workers"]) < 2 and time.monotonic() < deadline:
        time.sleep(0.2)
    assert killed[0] not in client.run(os.getpid).values()  # that process is gone (the nanny started another)


class Interrupted(Exception):
    pass


def test_an_interrupted_sweep_resumes_computing_only_what_is_missing(tmp_path, serial, client):
    def stop_after_three(row):
        if len(ResultStore(tmp_path, describe(SCENARIO, SPACE)).done()) == 3:
            raise Interrupted

    with pytest.raises(Interrupted):
        run_sweep(SCENARIO, SPACE, tmp_path, client=client, on_stored=stop_after_three)
    stored = ResultStore(tmp_path, describe(SCENARIO, SPACE)).done()
    assert len(stored) == 3
    computed = []
    table = run_sweep(SCENARIO, SPACE, tmp_path, client=client, on_stored=lambda row: computed.append(row["run"]))
    assert sorted(computed) == sorted(set(range(len(SPACE))) - stored)
    assert_same_bits(table, serial)


def test_runs_that_fail_are_reported_and_the_others_kept(tmp_path, client):
    # 1.5 ms is no multiple of the 1 ms step: simulate refuses it, so those tasks fail.
    space = Grid({"control_period": [1e-3, 1.5e-3], "push_start": [0.1], "push_duration": [0.1]})
    with pytest.raises(SweepIncompleteError) as error:
        run_sweep(SCENARIO, space, tmp_path, client=client)
    assert error.value.missing == [1] and isinstance(error.value.__cause__, ValueError)
    assert ResultStore(tmp_path, describe(SCENARIO, space)).done() == {0}


def test_any_row_reruns_alone_to_the_same_numbers(tmp_path, client):
    space = RandomSpace(
        {
            "push_force": Uniform(0.0, 300.0),
            "push_direction": Uniform(-math.pi, math.pi),
            "push_start": 0.1,
            "push_duration": 0.1,
            "drive_distance": 0.0,
            "pitch_noise": Uniform(0.0, 0.003),
            "pitch_rate_noise": Uniform(0.0, 0.03),
            "payload_mass": Uniform(0.0, 20.0),
            "delay_periods": Choice((0, 1)),
        },
        n=4,
        seed=5,
    )
    table = run_sweep(SCENARIO, space, tmp_path, client=client)
    row = table.iloc[2].to_dict()
    again = rerun(SCENARIO, row)
    for name, value in again.items():
        assert np.array_equal(np.float64(value).view(np.uint64), np.float64(row[name]).view(np.uint64)), name


def test_push_recovery_command_writes_the_table_and_heatmaps(tmp_path, capsys):
    from krang.cli import main

    assert (
        main(
            ["sweep", "push-recovery", "--runs", "3", "--duration", "0.3", "--workers", "1", "--output", str(tmp_path)]
        )
        == 0
    )
    table = pd.read_parquet(tmp_path / "results.parquet")
    assert len(table) == 3 and {"run", "seed", "payload_mass", "recovered", "settling_time"} <= set(table.columns)
    assert (tmp_path / "push-vs-payload.png").stat().st_size > 0
    assert (tmp_path / "direction-timing.png").stat().st_size > 0
    assert "3 runs" in capsys.readouterr().out


# -- faults: workers that die, runs that hang, damaged folders, two sweeps at once --------------------------


def _lossy_cluster(n_workers: int = 2):
    """Worker processes without a nanny: one that dies stays dead (as on a machine that ran out of memory)."""
    from distributed.deploy.subprocess import SubprocessCluster

    return SubprocessCluster(
        worker_class="distributed.Worker", n_workers=n_workers, threads_per_worker=1, dashboard_address=None
    )


def _serial_rows(serial: pd.DataFrame, store: ResultStore, numbers) -> None:
    """Store the serial table's rows ``numbers`` as the workers would have."""
    for k in numbers:
        store.write({column: serial[column].to_numpy()[k] for column in serial.columns})


def test_a_sweep_whose_workers_die_stops_at_the_deadline_and_resumes_to_the_serial_table(tmp_path, serial, client):
    # Runs with a push kill their worker from inside the run (os._exit), every time they are tried.
    dying = dataclasses.replace(
        SCENARIO, robot=functools.partial(sweep_faults.die_above, SCENARIO.robot, "push_force", 100.0, 1.0)
    )
    with _lossy_cluster() as cluster, distributed.Client(cluster) as lossy:
        lossy.wait_for_workers(2, timeout=120)  # the deadline is on losing workers, not on starting them
        with pytest.raises(SweepIncompleteError) as error:
            run_sweep(dying, SPACE, tmp_path, client=lossy, worker_timeout=2.0, stall_timeout=None)
        assert "no worker" in error.value.reason, str(error.value)
        assert lossy.nthreads() == {}  # every worker is gone: without the deadline this waits for ever
    runs = SPACE.runs()
    stored = ResultStore(tmp_path, describe(SCENARIO, SPACE)).done(runs)
    assert error.value.missing == sorted(set(range(len(SPACE))) - stored)
    assert {r.run for r in runs if r.params["push_force"] > 100} <= set(error.value.missing)
    assert str(error.value.missing[0]) in str(error.value)
    if stored:  # the finished runs are kept (in practice runs 0 to 3, which went first), as the serial run has them
        kept = pd.read_parquet(tmp_path / "results.parquet")
        assert list(kept["run"]) == sorted(stored)
        assert_same_bits(kept, serial[serial["run"].isin(stored)].reset_index(drop=True))
    computed = []
    table = run_sweep(SCENARIO, SPACE, tmp_path, client=client, on_stored=lambda row: computed.append(row["run"]))
    assert sorted(computed) == error.value.missing
    assert_same_bits(table, serial)


def test_a_run_that_never_ends_stops_the_sweep_at_the_stall_deadline(tmp_path):
    space = Grid({"push_force": [0.0, 250.0], "push_start": [0.1], "push_duration": [0.1]})
    stuck = dataclasses.replace(
        SCENARIO, robot=functools.partial(sweep_faults.hang_above, SCENARIO.robot, "push_force", 100.0)
    )
    with _lossy_cluster() as cluster, distributed.Client(cluster) as busy:
        busy.wait_for_workers(2, timeout=120)
        with pytest.raises(SweepIncompleteError) as error:
            run_sweep(stuck, space, tmp_path, client=busy, stall_timeout=5.0)
    assert 1 in error.value.missing and "no run finished" in error.value.reason
    assert error.value.missing == sorted({0, 1} - ResultStore(tmp_path, describe(SCENARIO, space)).done())


def test_bad_deadlines_are_named_errors(tmp_path):
    for name, value in (("worker_timeout", 0.0), ("stall_timeout", -1.0), ("worker_timeout", math.nan)):
        with pytest.raises(InvalidInputError) as error:
            run_sweep(SCENARIO, SPACE, tmp_path, **{name: value})
        assert error.value.argument == name


def _truncate(path):
    path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])


def _garbage(path):
    path.write_bytes(b"PAR1" + bytes(200) + b"PAR1")


def _other_seed(path):
    row = pd.read_parquet(path).iloc[0].to_dict()
    store = ResultStore(path.parents[1], describe(SCENARIO, SPACE))
    store.write({**row, "seed": row["seed"] + 1})


def _other_sweep(path):
    row = pd.read_parquet(path).iloc[0].to_dict()
    other = ResultStore(path.parents[2] / "other", describe(SCENARIO, Grid(SPACE.values, seed=8)))
    os.replace(other.write(row), path)


def _not_one_row(path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pq.read_table(path)  # its fingerprint kept, the row twice
    pq.write_table(pa.concat_tables([table, table]), path)


@pytest.mark.parametrize(
    "damage",
    [_truncate, _garbage, _other_seed, _other_sweep, _not_one_row],
    ids=lambda damage: damage.__name__.lstrip("_"),
)
def test_a_damaged_shard_is_computed_again_on_resume(tmp_path, serial, client, damage):
    folder = tmp_path / "sweep"
    store = ResultStore(folder, describe(SCENARIO, SPACE))
    _serial_rows(serial, store, range(len(SPACE)))
    runs = SPACE.runs()
    assert store.done(runs) == set(range(len(SPACE))) and not store.damaged  # negative control: all taken
    damage(store.shard(5))
    assert store.done(runs) == set(range(len(SPACE))) - {5} and list(store.damaged) == [5]
    assert 5 not in set(store.table(runs)["run"])  # the table builds without it
    computed = []
    with pytest.warns(RuntimeWarning, match="run 5"):
        table = run_sweep(SCENARIO, SPACE, folder, client=client, on_stored=lambda row: computed.append(row["run"]))
    assert computed == [5]
    assert_same_bits(table, serial)


@pytest.mark.parametrize(
    "name", ["notes.parquet", "run-000099.parquet", "run-7.parquet", "results.parquet", "run-000001.parquet.tmp"]
)
def test_a_foreign_file_among_the_shards_is_refused_by_name(tmp_path, name):
    store = ResultStore(tmp_path, describe(SCENARIO, SPACE))
    (store.shards / name).write_bytes(b"not ours")
    with pytest.raises(InvalidInputError) as error:
        run_sweep(SCENARIO, SPACE, tmp_path)
    assert error.value.argument == "results_dir" and name in str(error.value.got)


def test_temporary_files_of_interrupted_writes_are_not_foreign_and_go_under_the_lock(tmp_path):
    store = ResultStore(tmp_path, describe(SCENARIO, SPACE))
    leftover = store.shards / ".run-000003.parquet.0123456789abcdef.tmp"
    leftover.write_bytes(b"half a shard")
    assert store.done(SPACE.runs()) == set() and leftover.exists()  # a reader leaves it (a writer may be at it)
    with store.lock():
        assert not leftover.exists()


@pytest.mark.parametrize("text", ['{"scenario": "push-rec', "", "\x00\xff"])
def test_a_damaged_manifest_is_a_named_error(tmp_path, text):
    (tmp_path / "sweep.json").write_bytes(text.encode("latin-1"))
    with pytest.raises(InvalidInputError) as error:
        run_sweep(SCENARIO, SPACE, tmp_path)
    assert error.value.argument == "results_dir" and "sweep.json" in str(error.value.got)


def test_two_sweeps_into_one_folder_the_second_is_refused(tmp_path):
    store = ResultStore(tmp_path, describe(SCENARIO, SPACE))
    with store.lock():
        with pytest.raises(InvalidInputError) as error:
            run_sweep(SCENARIO, SPACE, tmp_path)
        assert error.value.argument == "results_dir" and f"process {os.getpid()}" in str(error.value.got)
    with store.lock():  # released at the end of the block
        pass


def test_the_lock_of_a_process_that_died_is_released(tmp_path):
    folder, description = tmp_path / "sweep", tmp_path / "description.json"
    description.write_text(json.dumps(describe(SCENARIO, SPACE)))
    store = ResultStore(folder, describe(SCENARIO, SPACE))
    script = (
        f"import json, time\nfrom krang_dyn.sweep.results import ResultStore\n"
        f"store = ResultStore({str(folder)!r}, json.loads(open({str(description)!r}).read()))\n"
        "with store.lock():\n    print('held', flush=True)\n    time.sleep(120)\n"
    )
    holder = subprocess.Popen(
        [sys.executable, "-c", script],
        stdout=subprocess.PIPE,
        text=True,
        cwd=os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(InvalidInputError) as error, store.lock():
            pass
        assert f"process {holder.pid}" in str(error.value.got)
    finally:
        holder.kill()  # SIGKILL: nothing runs in the holder to release the lock
        holder.wait()
    with store.lock():  # the kernel released it with the process
        pass


# -- progress --------------------------------------------------------------------------------------


def test_the_bar_shows_by_default_for_more_than_a_few_runs_or_a_terminal(monkeypatch):
    from krang_dyn.sweep.runner import PROGRESS_RUNS, show_progress

    monkeypatch.setattr(sys.stderr, "isatty", lambda: False, raising=False)
    assert show_progress(None, PROGRESS_RUNS + 1) and not show_progress(None, PROGRESS_RUNS)
    assert not show_progress(None, 0)
    assert show_progress(True, 1) and not show_progress(False, 100)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    assert show_progress(None, 1) and not show_progress(None, 0)


def test_a_sweep_of_eight_runs_shows_its_bar_unless_told_not_to(tmp_path, client, capsys):
    assert len(SPACE) > 4
    run_sweep(SCENARIO, SPACE, tmp_path / "default", client=client)
    bar = capsys.readouterr().err
    assert f"{len(SPACE)}/{len(SPACE)}" in bar and SCENARIO.name in bar
    run_sweep(SCENARIO, SPACE, tmp_path / "quiet", client=client, progress=False)
    assert capsys.readouterr().err == ""
    with pytest.raises(InvalidTypeError):
        run_sweep(SCENARIO, SPACE, tmp_path / "bad", client=client, progress="yes")
