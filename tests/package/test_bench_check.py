"""The benchmark machinery without timing: the interleaved ratio, the regression gate
(pytest-benchmark's ``--benchmark-compare-fail`` as ``make bench-check`` calls it)
on fabricated ratios, the slow-down switch and the page."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))

import check
import interleave
import page
import run

FAKE_BENCH = """
import os
import interleave

def test_fake(benchmark):
    value = float(os.environ["FAKE_RATIO"])
    benchmark.pedantic(lambda: interleave._advance(value), rounds=5)
"""


class FakeTime:
    """A perf_counter that each workload moves by its own fixed cost."""

    def __init__(self) -> None:
        self.now = 0.0

    def perf_counter(self) -> float:
        return self.now


def test_a_round_records_the_ratio_of_the_costs(monkeypatch):
    fake = FakeTime()
    monkeypatch.setattr(interleave.time, "perf_counter", fake.perf_counter)

    def ours():
        fake.now += 3e-6

    def floor():
        fake.now += 2e-6

    runner = interleave.Runner({"ours": ours}, {"floor": floor})
    before = interleave.clock()
    assert runner.round() == pytest.approx(1.5)
    assert interleave.clock() - before == pytest.approx(1.5)  # what pytest-benchmark records
    assert runner.median_times_us() == pytest.approx({"ours": 3.0, "floor": 2.0})


def test_per_call_divides_a_batch_by_its_states(monkeypatch):
    fake = FakeTime()
    monkeypatch.setattr(interleave.time, "perf_counter", fake.perf_counter)

    def batch():
        fake.now += 1000 * 4e-6

    def single():
        fake.now += 8e-6

    assert interleave.Runner({"batch": batch}, {"loop": single}, per_call=(1000, 1)).round() == pytest.approx(0.5)


def test_a_workload_on_both_sides_is_refused():
    with pytest.raises(ValueError, match="both sides"):
        interleave.Runner({"a": lambda: None}, {"a": lambda: None})


def _gate(tmp_path: Path, ratio: float, *extra: str) -> subprocess.CompletedProcess:
    (tmp_path / "bench_fake.py").write_text(FAKE_BENCH)
    command = run.pytest_command([str(tmp_path)], f"--benchmark-json={tmp_path / f'run{ratio}.json'}", *extra)
    environment = run.environment() | {"FAKE_RATIO": str(ratio)}
    return subprocess.run(command, cwd=tmp_path, env=environment, capture_output=True, text=True)


def test_a_slow_down_in_pytest_benchmarks_output_is_found(tmp_path):
    """failing() reads pytest-benchmark's own JSON (a fake ratio benchmark): 20 % passes, 30 % fails."""
    baseline = tmp_path / "run1.0.json"
    assert _gate(tmp_path, 1.0).returncode == 0 and baseline.is_file()
    for ratio in (1.2, 1.3):
        assert _gate(tmp_path, ratio, f"--benchmark-compare={baseline}").returncode == 0
    assert check.failing(baseline, tmp_path / "run1.3.json") == ["bench_fake.py::test_fake"]
    assert check.failing(baseline, tmp_path / "run1.2.json") == []


def _report(path: Path, ratio: float) -> None:
    path.write_text(json.dumps({"benchmarks": [{"fullname": "x::fd", "stats": {"median": ratio}}]}))


@pytest.mark.parametrize(
    "attempts, verdict",
    [
        ((1.2,), 0),  # noise within 25 %: passes
        ((1.3, 1.1), 0),  # a burst: the retry passes
        ((1.3, 1.3, 1.3), 1),  # a real slow-down persists through both retries
    ],
)
def test_the_gate_retries_and_fails_only_a_lasting_slow_down(tmp_path, attempts, verdict):
    baseline, results = tmp_path / "baseline.json", tmp_path / "last.json"
    _report(baseline, 1.0)
    measured = []

    def measure(tests):
        measured.append(tests)
        _report(results, attempts[len(measured) - 1])
        return 0

    assert check.gate(baseline, measure, results) == verdict
    assert measured == [None] + [["x::fd"]] * (len(attempts) - 1)  # retries measure the failing ratio only


MPC_RATIOS = [
    "mpc_step_light_over_derivatives",
    "mpc_step_full_over_derivatives",
    "mpc_knot_light_over_derivatives",
    "mpc_knot_full_over_derivatives",
]


def _mpc_name(param: str) -> str:
    return f"benchmarks/bench_ratios.py::test_ratio[{param}]"


def _reports(path: Path, medians: dict[str, float]) -> None:
    benchmarks = [
        {"fullname": name, "param": name.partition("[")[2].rstrip("]"), "stats": {"median": value}}
        for name, value in medians.items()
    ]
    path.write_text(json.dumps({"benchmarks": benchmarks}))


def test_the_mpc_ratios_are_declared_and_in_the_baseline():
    """One mechanism: the MPC's ratios are workloads.RATIOS entries (the ocp extra), stored in the baseline."""
    import workloads

    assert {name: workloads.RATIOS[name].extra for name in MPC_RATIOS} == dict.fromkeys(MPC_RATIOS, "ocp")
    stored = {bench["fullname"]: bench for bench in json.loads(check.BASELINE.read_text())["benchmarks"]}
    assert all(_mpc_name(name) in stored for name in MPC_RATIOS)


@pytest.mark.parametrize("regressed", MPC_RATIOS)
def test_a_regressed_or_missing_mpc_ratio_fails_the_gate(tmp_path, regressed, capsys):
    """Negative controls: each MPC ratio 30 % up in every attempt, or absent from a full check's
    results, fails the gate; all within 25 % passes."""
    baseline, results = tmp_path / "baseline.json", tmp_path / "last.json"
    medians = {_mpc_name(name): 70.0 for name in MPC_RATIOS} | {"x::fd": 1.0}
    _reports(baseline, medians)
    expected = set(medians)

    def measure_with(changed: dict[str, float | None]):
        def measure(tests):
            current = {name: value * 1.2 for name, value in medians.items()}
            for name, value in changed.items():
                if value is None:
                    current.pop(name)
                else:
                    current[name] = value
            _reports(results, current)
            return 0

        return measure

    assert check.gate(baseline, measure_with({}), results, expected=expected) == 0
    assert check.gate(baseline, measure_with({_mpc_name(regressed): 70.0 * 1.3}), results, expected=expected) == 1
    assert f"REGRESSED: {_mpc_name(regressed)}" in capsys.readouterr().out
    assert check.gate(baseline, measure_with({_mpc_name(regressed): None}), results, expected=expected) == 1
    assert f"MISSING (in the baseline, not measured): {_mpc_name(regressed)}" in capsys.readouterr().out


def test_without_the_ocp_extra_the_mpc_ratios_are_named_not_gated(tmp_path, monkeypatch, capsys):
    """Where Crocoddyl is absent the MPC ratios skip: a full check does not expect them and says so;
    with it installed, it expects them."""
    import workloads

    baseline = tmp_path / "baseline.json"
    _reports(baseline, {_mpc_name(name): 70.0 for name in MPC_RATIOS} | {_mpc_name("fd_over_aba"): 1.0})
    assert check.expected_names(baseline) == {_mpc_name(name) for name in MPC_RATIOS} | {_mpc_name("fd_over_aba")}
    monkeypatch.setitem(workloads.EXTRAS, "ocp", "no_such_module_krang_dyn")
    assert check.expected_names(baseline) == {_mpc_name("fd_over_aba")}
    printed = capsys.readouterr().out
    for name in MPC_RATIOS:
        assert (
            f"NOT GATED: {name} needs the ocp extra (no_such_module_krang_dyn): pip install 'krang-dyn[ocp]'" in printed
        )
    assert "fd_over_aba" not in printed


def test_updating_a_selection_keeps_the_other_baseline_entries(tmp_path):
    baseline, results = tmp_path / "baseline.json", tmp_path / "last.json"
    _reports(baseline, {"x::fd": 1.0, _mpc_name("mpc_step_light_over_derivatives"): 70.0})
    _reports(
        results, {_mpc_name("mpc_step_light_over_derivatives"): 60.0, _mpc_name("mpc_knot_full_over_derivatives"): 2.0}
    )
    check.write_baseline(results, baseline, replace_only=True)
    stored = {bench["fullname"]: bench["stats"]["median"] for bench in json.loads(baseline.read_text())["benchmarks"]}
    assert stored == {
        "x::fd": 1.0,
        _mpc_name("mpc_step_light_over_derivatives"): 60.0,
        _mpc_name("mpc_knot_full_over_derivatives"): 2.0,
    }
    check.write_baseline(results, baseline)  # a full update replaces the baseline
    assert "x::fd" not in baseline.read_text()


def test_the_gate_says_when_the_benchmarks_did_not_run(tmp_path):
    baseline, results = tmp_path / "baseline.json", tmp_path / "last.json"
    _report(baseline, 1.0)
    assert check.gate(baseline, lambda tests: 1, results) == 2


@pytest.mark.slow
def test_the_ratio_benchmarks_refuse_the_wall_clock(tmp_path):
    """Without the interleaved timer pytest-benchmark would record wall time, not ratios."""
    command = [
        sys.executable,
        "-m",
        "pytest",
        str(BENCHMARKS / "bench_ratios.py"),
        "-q",
        "-p",
        "no:cacheprovider",
        "-p",
        "pytest_benchmark.plugin",
        "-o",
        "python_files=bench_*.py",
        "-o",
        "addopts=",
        "-k",
        "gravity_over_pin",
    ]
    result = subprocess.run(command, cwd=BENCHMARKS.parent, env=run.environment(), capture_output=True, text=True)
    assert result.returncode != 0 and "--benchmark-timer=interleave.clock" in result.stdout


def test_slowdown_variable(monkeypatch):
    import workloads

    monkeypatch.setenv(workloads.SLOWDOWN_ENV, "mass_matrix=3")
    assert workloads._slowdowns() == {"mass_matrix": 3}

    class Robot:
        calls = 0

        def mass_matrix(self, q):
            Robot.calls += 1

    robot = Robot()
    workloads._slow_down(robot)
    robot.mass_matrix(None)
    assert Robot.calls == 3
    monkeypatch.setenv(workloads.SLOWDOWN_ENV, "mass_matrix=zero")
    with pytest.raises(ValueError, match=workloads.SLOWDOWN_ENV):
        workloads._slowdowns()


def test_every_headline_goal_is_a_gated_ratio():
    import workloads

    goals = {name: ratio.goal for name, ratio in workloads.RATIOS.items() if ratio.goal is not None}
    assert goals == {
        "mass_nonlinear_over_crba_nle": 1.25,
        "fd_over_aba": 1.25,
        "coriolis_over_pin": 1.7,
        "ee_jacobian_over_pin": 2.0,
        "derivatives_over_pin": 2.0,
        "simulation_step_over_floor": 3.0,
        "batch1000_over_loop": pytest.approx(1 / 1.5),
        "symbolic_ours_over_reference": 0.01,
        "wbc_tick_over_aba": 25.0,
        "batch1000_over_parallel_aba": 1.15,
        "simulation_over_mujoco_rk4": 1.0,
        "simulation_at_period_over_mujoco_implicitfast": 1.0,
        "batch64_simulation_over_floor": 1.3,
        "batch64_simulation_over_sequential": 1.0,
        "upkie_fd_over_aba": 3.0,
        "upkie_core_fd_over_aba": 3.0,
        "upkie_derivatives_over_pin": 4.0,
        "mpc_knot_light_over_derivatives": 1.5,
        "mpc_knot_full_over_derivatives": 1.5,
    }


def test_the_baseline_holds_every_ratio():
    """The gate compares the ratios the baseline has: a ratio missing there would go ungated."""
    import workloads

    stored = {bench["param"] for bench in json.loads(check.BASELINE.read_text())["benchmarks"]}
    assert set(workloads.RATIOS) <= stored, sorted(set(workloads.RATIOS) - stored)


def _bench(param: str, median: float, goal, robot: str = "", **times) -> dict:
    extra = {
        "description": param,
        "goal": goal,
        "robot": robot,
        "per_call": [1, 1],
        "numerator": ["ours"],
        "denominator": ["floor"],
        "median_us": {"ours": times.get("ours", 2.0), "floor": times.get("floor", 1.0)},
    }
    if robot:
        extra.update(
            bodies=times["bodies"],
            n_speeds=times["bodies"] - 1,
            median_us={"forward_dynamics": 2.0 * times["bodies"], "pin.aba": 1.5 * times["bodies"]},
        )
    return {
        "name": f"test_ratio[{param}]",
        "param": param,
        "fullname": f"x::test_ratio[{param}]",
        "stats": {"median": median},
        "extra_info": extra,
    }


def test_page_marks_goals_and_draws_the_size_plot(tmp_path):
    report = {
        "datetime": "2026-12-13T04:00:00",
        "machine_info": {"machine": "x86_64", "python_version": "3.11"},
        "commit_info": {"id": "abc"},
        "benchmarks": [
            _bench("fd_over_aba", 1.1, 1.25),
            _bench("coriolis_over_pin", 1.9, 1.7),
            _bench("size_fd_over_aba[small]", 1.2, None, "small", bodies=10),
            _bench("size_fd_over_aba[large]", 1.1, None, "large", bodies=60),
        ],
    }
    results, output = tmp_path / "last.json", tmp_path / "performance.md"
    results.write_text(json.dumps(report))
    assert page.main(["--results", str(results), "--output", str(output)]) == 0
    text = output.read_text()
    assert "| `fd_over_aba` | fd_over_aba | 1.100 | 1.100-1.100 | <= 1.25 | yes |" in text
    assert "| `coriolis_over_pin` | coriolis_over_pin | 1.900 | 1.900-1.900 | <= 1.7 | **no** |" in text
    assert "| small | 10 | 9 | 20.0 (15.0) | 1.20 |" in text
    assert (tmp_path / page.PLOT_NAME).stat().st_size > 1000


def test_processes_merge_to_the_median_of_their_medians(tmp_path):
    """make bench's value of a ratio is the median over processes, with their range on the page."""
    paths = []
    for k, (ratio, ours) in enumerate(((1.3, 3.0), (1.1, 2.0), (1.2, 2.5))):
        report = {
            "datetime": "2026-12-13T04:00:00",
            "machine_info": {},
            "commit_info": {},
            "benchmarks": [_bench("fd_over_aba", ratio, 1.25, ours=ours) | {"fullname": "x::fd"}],
        }
        report["benchmarks"][0]["extra_info"]["load_average"] = 0.5 + k
        paths.append(tmp_path / f"process{k}.json")
        paths[-1].write_text(json.dumps(report))
    run.merge(paths, tmp_path / "last.json")
    merged = json.loads((tmp_path / "last.json").read_text())["benchmarks"][0]
    assert merged["stats"]["median"] == 1.2 and merged["extra_info"]["process_medians"] == [1.3, 1.1, 1.2]
    assert merged["extra_info"]["median_us"] == {"ours": 2.5, "floor": 1.0}
    assert merged["extra_info"]["load_average"] == 2.5
    assert "1.200  (1.100-1.300)  goal <= 1.25: met" in run.summary(tmp_path / "last.json")[0]
