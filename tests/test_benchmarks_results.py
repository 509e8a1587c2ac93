"""The benchmark results file, the scaling fit and the performance page made from them."""

from __future__ import annotations

import numpy as np
import pytest

from timid.benchmarks import PAPER_TEST_SET_SECONDS, fit_scaling, matmul_flops, record, render_page, target_rows


def test_record_merges_sections_with_machine_and_load(tmp_path):
    path = tmp_path / "bench.json"
    record("a", {"x": 1.0}, path)
    results = record("b", {"y": 2}, path)
    assert set(results["sections"]) == {"a", "b"} and results["sections"]["a"]["x"] == 1.0
    assert results["machine"]["cores"] >= 1 and "load_average_1min" in results["sections"]["b"]


def test_scaling_fit_recovers_a_known_linear_plus_quadratic_cost():
    lengths = 2.0 ** np.arange(4, 13)
    seconds = 1e-4 * lengths + 1e-7 * lengths ** 2  # the terms are equal at T = 1000
    fit = fit_scaling(lengths, seconds)
    assert fit["linear_s"] == pytest.approx(1e-4) and fit["quadratic_s"] == pytest.approx(1e-7)
    assert fit["crossover"] == pytest.approx(1000)
    # log-log slope over 256..4096 of the same curve, by hand with numpy
    upper = lengths >= 256
    slope = np.polyfit(np.log(lengths[upper]), np.log(seconds[upper]), 1)[0]
    assert fit["exponent"] == pytest.approx(slope) and 1.5 < slope < 2


def test_a_linear_cost_has_no_crossover():
    lengths = np.array([16, 32, 64, 128])
    fit = fit_scaling(lengths, 0.01 * lengths)
    assert fit["exponent"] == pytest.approx(1) and fit["crossover"] is None


def test_matmul_throughput_is_positive_and_finite():
    flops = matmul_flops("fp32", size=64, seconds=0.05)
    assert np.isfinite(flops) and flops > 1e6


def test_targets_are_judged_in_their_direction_and_the_page_shows_them():
    results = {"machine": {"cpu": "test cpu", "cores": 2},
               "sections": {"predict": {"real_time_factor": 12.0, "load_average_1min": 3.5},
                            "monitor": {"frames_per_second": 80.0, "latency_p99_ms": 40.0},
                            "inference_timid": {"seconds": 0.3}}}
    rows = {row["section"] + "." + row["target"].split(":")[0]: row for row in target_rows(results)}
    predict = rows["predict.`timid predict`"]
    assert predict["met"] is True and predict["ratio"] == pytest.approx(1.2)
    monitor = [r for r in target_rows(results) if r["section"] == "monitor"]
    assert [r["met"] for r in monitor] == [False, True]  # 80 < 100 frames/s; 40 <= 100 ms
    timid = next(r for r in target_rows(results) if r["target"].endswith("TIMID (s)"))
    assert timid["ratio"] == pytest.approx(0.3 / PAPER_TEST_SET_SECONDS)
    page = render_page(results, figure="images/scaling.png")
    assert "| `timid predict`: video frames/s over the video's fps | >= 10 | 12 | 1.2 | yes | 3.5 |" \
        in page
    assert "not measured" in page and "![scaling](images/scaling.png)" in page
    assert "test cpu, 2 cores" in page
    assert "below the ceiling" not in page  # no account without its measurement
    results["sections"]["backbone_time"] = {
        "depthwise_flop_share": 0.05, "depthwise_time_share": 0.4,
        "elementwise_time_share": 0.25, "dense_conv_time_share": 0.35}
    account = render_page(results)
    assert "do 5% of its FLOPs but take 40% of its time" in account and "another 25%" in account



def test_scaling_figure_draws_each_mode_with_its_fit_and_crossover():
    import matplotlib

    matplotlib.use("Agg")
    from timid.viz.performance import plot_inference_scaling

    lengths = [16, 64, 256, 1024, 4096]
    modes = {}
    for mode, (a, b) in {"full": (1e-4, 1e-7), "stream": (1e-3, 0.0)}.items():
        seconds = [a * t + b * t * t for t in lengths]
        modes[mode] = {"lengths": lengths, "seconds": seconds, "fit": fit_scaling(lengths, seconds)}
    ax = plot_inference_scaling({"modes": modes}).axes[0]
    assert len(ax.get_legend().get_texts()) == 2
    # points and fitted curve per mode, one dotted crossover line (the full mode's, at T = 1000)
    crossings = [line for line in ax.get_lines() if line.get_linestyle() == ":"]
    assert len(crossings) == 1 and crossings[0].get_xdata()[0] == pytest.approx(1000)
    fitted = [line for line in ax.get_lines() if line.get_linestyle() == "-"][0]
    np.testing.assert_allclose(fitted.get_ydata()[-1], 1e-4 * 4096 + 1e-7 * 4096 ** 2, rtol=1e-6)
    page = render_page({"sections": {"scaling": {f"{m}_{k}": v for m, r in modes.items()
                                                 for k, v in r["fit"].items()}}})
    assert "overtakes the linear one at about 1,000 segments" in page
    assert "stream: time grows as T^1.00" in page and "dominates throughout" in page
