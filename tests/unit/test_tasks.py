"""Where tasks run (:mod:`smasense.tasks`), and how findings are judged over many benches
(:mod:`smasense.paper.benches`)."""

from __future__ import annotations

import os

import pytest

from smasense.paper import benches
from smasense.tasks import Tasks


def square_after(job: tuple[int, float]) -> tuple[int, int]:
    import time

    k, wait_s = job
    time.sleep(wait_s)                 # the later jobs finish first: order must come from the jobs, not the clock
    return k * k, os.getpid()


def boom(k: int) -> int:
    if k == 2:
        raise ZeroDivisionError("task 2")
    return k


def test_results_come_in_the_jobs_order_and_each_is_reported_as_it_finishes():
    done: list[int] = []
    with Tasks(2) as tasks:
        out = tasks.map(square_after, [(0, 0.6), (1, 0.3), (2, 0.0)], on_done=done.append)
    assert [r for r, _ in out] == [0, 1, 4]
    assert sorted(done) == [0, 1, 2]
    assert os.getpid() not in {pid for _, pid in out}, "two workers run in their own processes"
    here: list[int] = []
    assert Tasks(1).map(boom, [0, 1], on_done=here.append) == [0, 1] and here == [0, 1]


def test_a_tasks_exception_is_raised_to_the_caller():
    with Tasks(2) as tasks, pytest.raises(ZeroDivisionError, match="task 2"):
        tasks.map(boom, [0, 1, 2, 3])
    with pytest.raises(ValueError, match="at least 1"):
        Tasks(0)


def found(claim: str, reproduced: bool, value: float | None) -> dict:
    return {"claim": claim, "scenario": "s", "rule": "r", "figure": "f", "bound": 1.0, "reproduced": reproduced,
            "value": value}


def test_a_finding_over_benches_has_the_rate_its_rule_held_and_the_verdict_the_rule_gives_it():
    per_bench = [[found("a", True, 2.0), found("b", True, 0.5)],
                 [found("a", True, 3.0)],                          # bench 1 did not state "b": not held there
                 [found("a", False, 0.9), found("b", False, None)]]
    rows = {r["claim"]: r for r in benches.over_benches(per_bench)}
    a, b = rows["a"], rows["b"]
    assert (a["held"], a["benches"], a["rate"], a["verdict"]) == (2, 3, 2 / 3, "mixed")
    assert a["median"] == 2.0 and a["p5"] == pytest.approx(0.9 + 0.1 * 1.1) and a["valued"] == 3
    assert (b["held"], b["stated"], b["verdict"], b["valued"]) == (1, 2, "mixed", 1)
    assert b["per_bench"] == [{"reproduced": True, "value": 0.5}, None, {"reproduced": False, "value": None}]
    assert [benches.verdict(x) for x in (1.0, 0.9, 0.89, 0.11, 0.1, 0.0)] == \
        ["reproduced", "reproduced", "mixed", "mixed", "not reproduced", "not reproduced"]


def test_bench_k_is_the_reproduction_of_seed_plus_a_stride_and_bench_zero_is_the_one_bench_run(tmp_path):
    jobs = benches.bench_jobs(3, benches.BenchJob(k=0, seed=7, bench_seed=2, quick=True, out=str(tmp_path)))
    assert [(j.k, j.seed, j.bench_seed, j.out) for j in jobs] == [
        (k, 7 + benches.STRIDE * k, 2 + benches.STRIDE * k, str(tmp_path / f"bench_{k}")) for k in range(3)]
    with pytest.raises(ValueError, match="at least 1"):
        benches.bench_jobs(0, jobs[0])


def test_a_bench_its_own_data_stops_is_that_benchs_result_and_a_bug_is_raised(monkeypatch, tmp_path):
    from smasense.control.thermal import ThermalModelError

    def unstable(out, **kw):
        raise ThermalModelError("a1 = 1.0009: |a1| must be < 1 (a stable model)")

    monkeypatch.setattr(benches, "reproduce", unstable)
    job = benches.BenchJob(k=1, seed=10_000, bench_seed=10_000, quick=True, out=str(tmp_path / "bench_1"))
    r = benches.run_bench(job)
    assert r["error"] == "ThermalModelError: a1 = 1.0009: |a1| must be < 1 (a stable model)"
    assert r["summary"]["findings"] == [] and (r["k"], r["seed"]) == (1, 10_000)
    rows = benches.over_benches([[found("a", True, 1.0)], r["summary"]["findings"]])
    assert rows[0]["held"] == 1 and rows[0]["benches"] == 2 and rows[0]["per_bench"][1] is None

    def bug(out, **kw):
        raise ZeroDivisionError("a bug in a stage")

    monkeypatch.setattr(benches, "reproduce", bug)
    with pytest.raises(ZeroDivisionError):
        benches.run_bench(job)
