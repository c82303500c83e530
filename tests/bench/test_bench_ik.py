"""The IK benchmark module runs and reports sane solver results (not a timing test)."""
from virtooair.bench import MODULES, BenchOptions
from virtooair.bench import ik as bench_ik


def test_ik_benchmark_quick_run_reports_converged_ccd():
    assert "ik" in MODULES
    res = {r.name: r for r in bench_ik.run(BenchOptions(quick=True))}
    fast = res["CCD one arm (scalar)"]
    assert fast.baseline == "CCD one arm (numpy reference)" and fast.samples.size == 600
    assert fast.extra["residual_mm"]["max"] <= 1.0 and fast.extra["unconverged"] == 0   # reachable ones
    assert fast.extra["out_of_reach"] <= 6                       # network spine3 off → rare, flagged
    assert fast.extra["sweeps"]["max"] <= 2
    assert res["CCD one arm (numpy reference)"].samples.size == 200
    assert res["refine: neck + 2 arms CCD + assembly"].samples.size == 300
