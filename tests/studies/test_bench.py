"""The speed targets of `headscan bench`: each is judged from its measured value, a missing
measurement is never met, and the results page shows every one."""

from __future__ import annotations

import json

import pytest

from ocp.outputs import report
from ocp.studies import bench


def measured(ratio: float = 0.6, sweep: float = 2.0, objective: float = 2352.0) -> dict:
    """A benchmark.json's sections, with the values the targets read."""
    return {
        "pointwise_vs_ocp": {"ratios": {"ocp_wall_over_pointwise_wall": ratio},
                             "ocp": {"objective": objective, "within_limits": True}},
        "pointwise_vs_ocp_payload_3kg": {"ratios": {"ocp_wall_over_pointwise_wall": 2 * ratio}},
        "full_head": {"wall_s_median": 0.9},
        "constrained": {"ratio": 1.2},
        "commands": {"solve": {"wall_s_median": 3.0}},
        "sweep": {"speedup": sweep},
        "scaling": {"largest_step_exponent": None},
    }


def test_targets_are_judged_from_the_values(monkeypatch):
    monkeypatch.setattr(bench, "committed_objective", lambda: 2352.0)
    t = bench.targets(measured())
    assert t["ocp_over_pointwise_default"]["met"]
    assert not t["ocp_over_pointwise_payload_3kg"]["met"]  # 1.2 > 1
    assert t["full_head_ocp_wall"]["met"] and t["constrained_over_free"]["met"]
    assert not t["solve_command_wall"]["met"]
    assert not t["points_command_wall"]["met"]  # not measured: never met
    assert t["sweep_speedup"]["met"]  # an at-least target
    assert not t["scaling_exponent"]["met"]
    assert t["ocp_objective_unchanged"]["value"] == 0.0


@pytest.mark.parametrize("objective, met", [(2352.0 * (1 + 5e-7), True),
                                            (2352.0 * (1 + 2e-6), False)])
def test_objective_target_is_relative_to_the_committed_result(monkeypatch, objective, met):
    monkeypatch.setattr(bench, "committed_objective", lambda: 2352.0)
    assert bench.targets(measured(objective=objective))["ocp_objective_unchanged"]["met"] is met


def test_without_a_committed_result_the_objective_target_is_not_met(monkeypatch):
    monkeypatch.setattr(bench, "committed_objective", lambda: None)
    assert not bench.targets(measured())["ocp_objective_unchanged"]["met"]


def test_the_results_page_lists_every_target(monkeypatch):
    monkeypatch.setattr(bench, "committed_objective", lambda: 2352.0)
    t = bench.targets(measured(sweep=1.2))
    lines = report._targets_table(t)
    rows = [line for line in lines if line.startswith("| ") and "---" not in line][1:]
    assert len(rows) == len(t)
    assert sum("**no**" in r for r in rows) == sum(not v["met"] for v in t.values())
    json.dumps(t, allow_nan=False)  # strict JSON, as benchmark.json is written


def test_alternated_rounds_call_every_function_in_turn(monkeypatch):
    """Each round calls every fn once, in order; each fn's times are its own calls' (a fake
    clock that advances by the fn's own duration) and its result the last call's."""
    calls: list[str] = []
    clock = [0.0]
    monkeypatch.setattr(bench.time, "perf_counter", lambda: clock[0])

    def fn(name: str, seconds: float):
        def call():
            calls.append(name)
            clock[0] += seconds
            return (name, calls.count(name))
        return call

    out = bench.alternated({"a": fn("a", 1.0), "b": fn("b", 3.0)}, 3)
    assert calls == ["a", "b"] * 3
    assert out["a"] == ([1.0] * 3, ("a", 3)) and out["b"] == ([3.0] * 3, ("b", 3))


def test_ratio_targets_keep_the_range_of_their_rounds(monkeypatch):
    """A ratio of medians keeps its rounds' least and largest value (round_ratios: one fn's
    time over the other's in the same round), and the results page shows that range."""
    monkeypatch.setattr(bench, "committed_objective", lambda: 2352.0)
    m = measured()
    m["pointwise_vs_ocp_payload_3kg"]["ratios"]["ocp_wall_over_pointwise_wall_rounds"] = (
        bench.round_ratios([3.0, 1.0, 2.2], [2.0, 1.0, 2.0]))
    t = bench.targets(m)
    assert t["ocp_over_pointwise_payload_3kg"]["rounds"] == {"count": 3, "least": 1.0,
                                                             "largest": 1.5}
    assert "rounds" not in t["ocp_over_pointwise_default"]   # none measured: none shown
    m["constrained"]["ratio_rounds"] = [1.1, 1.3]
    assert bench.targets(m)["constrained_over_free"]["rounds"]["largest"] == 1.3
    row = next(line for line in report._targets_table(t) if "3 kg" in line)
    assert "1.2 [1-1.5]" in row


def test_the_results_page_gives_the_sweeps_ceiling_over_the_serial_run(tmp_path):
    """The page quotes the serial run's case walls (two threads, one), its own work besides
    them and the ceiling that benchmark.json records (the committed run's other sections)."""
    from conftest import ROOT

    b = json.loads((ROOT / "results" / "benchmark.json").read_text())
    b["sweep"]["case_wall_s_sum"].update(serial=3.63, serial_one_thread=4.45)
    b["sweep"].update(parent_s=0.27, ceiling_over_serial=1.69)
    (tmp_path / "benchmark.json").write_text(json.dumps(b))
    page = " ".join(report._bench_section(tmp_path))
    assert "cases took 3.6 s (on one thread each 4.5 s)" in page
    assert "figure) 0.27 s" in page and "would be 1.69x faster than the serial run" in page
    del b["sweep"]["ceiling_over_serial"]   # a benchmark.json from before: no such sentence
    (tmp_path / "benchmark.json").write_text(json.dumps(b))
    assert "faster than the serial run" not in " ".join(report._bench_section(tmp_path))


def test_the_sweeps_ceiling_is_the_parents_work_and_the_cases_split_evenly(monkeypatch):
    """On a fake clock, the serial sweep's cases take 0.1 s each and its parent 0.3 s more,
    the cluster's 0.12 s each: the ceiling over the serial run is its wall over 0.3 s and
    the cluster's case time shared by the workers (no cluster cost beyond)."""
    from ocp.studies import sweep

    clock = [0.0]
    monkeypatch.setattr(bench.time, "perf_counter", lambda: clock[0])
    monkeypatch.setattr(bench, "parallel_ceiling", lambda workers, repeats: {
        "workers": workers, "alone_s": 1.0, "together_s": 1.0, "speedup_ceiling": 2.0})
    monkeypatch.setattr(bench.os, "cpu_count", lambda: 2)

    def run_sweep(env, base, params, out, quiet=False, serial=False, dask_defaults=False):
        grid = sweep.cases(params)
        case = 0.1 if serial else 0.12
        clock[0] += 0.3 + (len(grid) * case if serial else len(grid) * case / 2 + 0.2)
        return [{"case": sweep.case_id(c), "ok": True, "status": "converged", "objective": 1.0,
                 "wall_s": case} for c in grid]

    monkeypatch.setattr(sweep, "run_sweep", run_sweep)
    out = bench.sweep_speedup("environment.toml", [], quick=True)
    n = out["cases"]
    serial, cluster = 0.3 + 0.1 * n, 0.3 + 0.12 * n / 2 + 0.2
    assert out["serial_s"] == pytest.approx(serial)
    assert out["speedup"] == pytest.approx(serial / cluster)
    assert out["parent_s"] == pytest.approx(0.3)
    assert out["ceiling_over_serial"] == pytest.approx(serial / (0.3 + 0.12 * n / 2))


@pytest.mark.parametrize("quick, written", [(True, "benchmark-quick.json"),
                                            (False, "results/benchmark.json")])
def test_a_quick_bench_does_not_write_over_the_committed_file(root, tmp_path, monkeypatch,
                                                               capsys, quick, written):
    """Without --out a --quick run writes benchmark-quick.json, not results/benchmark.json."""
    from ocp import cli
    from ocp.studies import bench

    m = {"wall_s_median": 1.0, "objective": 1.0, "within_limits": True}
    monkeypatch.setattr(bench, "run_all", lambda *a, **k: {
        "pointwise_vs_ocp": {"pointwise": m, "ocp": m}, "targets": {}})
    monkeypatch.chdir(tmp_path)
    args = ["bench", str(root / "environment.toml"), "--quiet", *(["--quick"] if quick else [])]
    assert cli.main(args) == 0
    files = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*") if p.is_file())
    assert files == [written]
    assert ("--quick run" in capsys.readouterr().out) == quick
