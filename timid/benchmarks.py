"""Benchmark results: one JSON of measured figures, each beside the reference it is a ratio to.

``make benchmark`` runs ``tests/benchmarks`` (marker ``benchmark``); each test
calls :func:`record` with its section's figures, which merges them into
:func:`results_path` (``outputs/benchmarks.json`` or ``$TIMID_BENCHMARKS``)
together with the machine and its load average at that moment: on a shared
machine the load says how far a figure is from an idle one. The machine's own
ceiling is measured here too (:func:`matmul_flops`), and :func:`fit_scaling`
fits the growth of inference time with video length.
"""

from __future__ import annotations

import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from timid.io import atomic_write_json, read_json
from timid.paths import REPO_ROOT

#: The paper's inference time of TIMID on its whole test set (RTX 5090): 0.02 min.
PAPER_TEST_SET_SECONDS = 0.02 * 60


def results_path() -> Path:
    return Path(os.environ.get("TIMID_BENCHMARKS", REPO_ROOT / "outputs" / "benchmarks.json"))


def machine() -> dict[str, Any]:
    """What the figures were measured on."""
    import torch

    model = next((line.split(":", 1)[1].strip() for line in
                  Path("/proc/cpuinfo").read_text().splitlines()
                  if line.startswith("model name")), platform.processor()) \
        if Path("/proc/cpuinfo").is_file() else platform.processor()
    return {"cpu": model, "cores": os.cpu_count(), "torch": torch.__version__,
            "python": platform.python_version()}


def record(section: str, figures: dict[str, Any], path: str | os.PathLike | None = None
           ) -> dict[str, Any]:
    """Merge ``figures`` as ``section`` into the results file (atomically); returns the whole."""
    path = Path(path) if path else results_path()
    results = read_json(path) if path.is_file() else {}
    results["machine"] = machine()
    results.setdefault("sections", {})[section] = figures | {
        "measured_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "load_average_1min": round(os.getloadavg()[0], 2)}
    atomic_write_json(path, results)
    return results


def matmul_flops(dtype: str = "fp32", size: int = 1024, seconds: float = 1.0) -> float:
    """Measured square matrix-multiply throughput in FLOP/s (``2 n^3`` per product), all threads."""
    import torch

    kind = {"fp32": torch.float32, "bf16": torch.bfloat16}[dtype]
    a, b = torch.randn(size, size, dtype=kind), torch.randn(size, size, dtype=kind)
    for _ in range(2):
        a @ b  # warm-up
    products, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        a @ b
        products += 1
    return 2 * size ** 3 * products / (time.perf_counter() - start)


def fit_scaling(lengths, seconds) -> dict[str, float | None]:
    """Growth of time with length: the log-log slope over the longer half, and ``a T + b T^2``.

    ``crossover`` is the length ``a / b`` beyond which the quadratic term (the
    attention matrix) costs more than the linear one; ``None`` when the quadratic
    term is under 1 % of the time even at the longest length measured.
    """
    lengths, seconds = np.asarray(lengths, dtype=float), np.asarray(seconds, dtype=float)
    upper = lengths >= np.median(lengths)
    exponent = float(np.polyfit(np.log(lengths[upper]), np.log(seconds[upper]), 1)[0])
    # least squares on relative error: each point weighted by 1 / time
    design = np.stack([lengths, lengths ** 2], axis=1) / seconds[:, None]
    (a, b), *_ = np.linalg.lstsq(design, np.ones_like(seconds), rcond=None)
    longest = lengths.max()
    negligible = b * longest ** 2 < 0.01 * (a * longest + b * longest ** 2)
    return {"exponent": exponent, "linear_s": float(a), "quadratic_s": float(b),
            "crossover": None if negligible or a <= 0 else float(a / b)}


def frame_flops(backbone) -> int:
    """FLOPs (2 per multiply-add, as in :func:`matmul_flops`) of one frame through a frame backbone."""
    import torch
    from torch.utils.flop_counter import FlopCounterMode

    frame = torch.zeros(1, 3, backbone.input_size, backbone.input_size)
    if backbone.channels_last:
        frame = frame.contiguous(memory_format=torch.channels_last)
    with torch.inference_mode(), FlopCounterMode(display=False) as counter:
        backbone.embed_frames(frame)
    return int(counter.get_total_flops())


#: The issue's targets on a 2-core CPU: (label, section, key, target, "min" or "max").
TARGETS = (
    ("`timid predict`: video frames/s over the video's fps", "predict", "real_time_factor",
     10.0, "min"),
    ("`timid monitor`: sustained frames/s of 224x224 input", "monitor", "frames_per_second",
     100.0, "min"),
    ("`timid monitor`: per-segment latency p99 (ms)", "monitor", "latency_p99_ms", 100.0, "max"),
    ("whole default test set, TIMID (s)", "inference_timid", "seconds", PAPER_TEST_SET_SECONDS,
     "max"),
    ("whole default test set, PEL4VAD (s)", "inference_pel4vad", "seconds",
     PAPER_TEST_SET_SECONDS, "max"),
    ("backbone fp32: share of the measured matmul ceiling", "backbone_fp32", "share_of_ceiling",
     0.5, "min"),
    ("backbone bf16: share of the measured matmul ceiling", "backbone_bf16", "share_of_ceiling",
     0.5, "min"),
)


def _number(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return str(value)
    return f"{value:.3g}" if abs(value) < 1000 else f"{value:,.0f}"


def target_rows(results: dict[str, Any]) -> list[dict[str, Any]]:
    """Each target with its measured figure, the ratio measured / target and whether it is met."""
    rows = []
    for label, section, key, target, kind in TARGETS:
        figures = results.get("sections", {}).get(section, {})
        value = figures.get(key)
        met = None if value is None else (value >= target if kind == "min" else value <= target)
        rows.append({"target": label, "section": section, "goal": f"{'>=' if kind == 'min' else '<='} "
                     f"{_number(target)}", "measured": value,
                     "ratio": None if value is None else value / target, "met": met,
                     "load_average_1min": figures.get("load_average_1min")})
    return rows


def _load_note(results: dict[str, Any], machine_info: dict[str, Any]) -> list[str]:
    loads = [f.get("load_average_1min") or 0 for f in results.get("sections", {}).values()]
    cores = machine_info.get("cores") or 1
    if not loads or max(loads) <= cores:
        return []
    return [f"**Measured under load**: the load average reached {max(loads):.1f} on {cores} "
            "cores while these figures were taken (other jobs shared the machine), so they "
            "understate what an idle machine gives; rerun `make benchmark` on a quiet machine.",
            ""]


def _backbone_account(time_shares: dict[str, Any] | None) -> list[str]:
    """What keeps the backbone below the matmul ceiling, from the ``backbone_time`` section."""
    if not time_shares:
        return []
    return ["", "## What keeps the backbone below the ceiling", "",
            "EfficientNet-Lite0 is made of depthwise-separable convolutions. Its depthwise "
            f"convolutions do {time_shares['depthwise_flop_share']:.0%} of its FLOPs but take "
            f"{time_shares['depthwise_time_share']:.0%} of its time: each output value is a "
            "few multiply-adds over a small window of one channel, so they wait on memory, "
            "not on arithmetic. Element-wise work (ReLU6 clamps, the padding copies of the "
            "strided convolutions, residual additions, pooling) takes another "
            f"{time_shares['elementwise_time_share']:.0%}. Only the dense convolutions (1x1 "
            "and the stem), matrix products that can come near the ceiling, take "
            f"{time_shares['dense_conv_time_share']:.0%}. The ceiling is that of large square "
            "matrix products; reaching half of it would need the element-wise work fused into "
            "the convolutions by a graph compiler, which this project does not use. Batch "
            "norms are already folded into the convolutions and symmetric padding moved into "
            "them (`timid.features.backbones.prepare_for_inference`)."]


def render_page(results: dict[str, Any], figure: str | None = None) -> str:
    """The book's performance page (Markdown) for a results dict."""
    machine_info = results.get("machine", {})
    lines = ["# Performance", "",
             "Every figure below was measured by `make benchmark` (`tests/benchmarks/`) and read "
             "from its results file; ratios are to a reference measured in the same run (the "
             "machine's own matrix-multiply ceiling, the video's frame rate) or to the paper's "
             "published figure. The load average beside each section is the machine's at that "
             "moment: on a shared machine a load above its core count means other jobs took "
             "part of the cores.", "",
             f"Machine: {machine_info.get('cpu', '?')}, {machine_info.get('cores', '?')} cores, "
             f"torch {machine_info.get('torch', '?')} (threads per section in `threads`).", "",
             *_load_note(results, machine_info), "## Targets", "",
             "| target | goal | measured | ratio | met | load (1 min) |",
             "| --- | --- | --- | --- | --- | --- |"]
    for row in target_rows(results):
        met = {True: "yes", False: "**no**", None: "not measured"}[row["met"]]
        lines.append(f"| {row['target']} | {row['goal']} | {_number(row['measured'])} | "
                     f"{_number(row['ratio'])} | {met} | {_number(row['load_average_1min'])} |")
    lines += _backbone_account(results.get("sections", {}).get("backbone_time"))
    lines += ["", "## Every figure", ""]
    for section, figures in sorted(results.get("sections", {}).items()):
        lines += [f"### {section}", "", "| figure | value |", "| --- | --- |"]
        lines += [f"| {key} | {_number(value)} |" for key, value in figures.items()
                  if not isinstance(value, (list, dict))]
        lines.append("")
    scaling = results.get("sections", {}).get("scaling", {})
    if figure or scaling:
        lines += ["## How inference cost grows with video length", "",
                  "TIMID at the default profile's sizes on one thread: `full` scores the whole "
                  "video in one pass, `causal` is its causal mode in one pass, `stream` feeds "
                  "the causal mode one segment at a time with the past's keys and values cached "
                  "(what `timid monitor` does), `prefix` re-runs the full model on every prefix "
                  "(measured up to 512 segments).", ""]
        for mode in ("full", "causal", "stream", "prefix"):
            if f"{mode}_exponent" not in scaling:
                continue
            crossover = scaling.get(f"{mode}_crossover")
            where = "the linear term dominates throughout" if crossover is None else \
                f"the quadratic term overtakes the linear one at about {crossover:,.0f} segments"
            lines.append(f"- {mode}: time grows as T^{scaling[f'{mode}_exponent']:.2f} over the "
                         f"longer half of the lengths; fitted a T + b T^2: {where}.")
        if figure:
            lines += ["", f"![scaling]({figure})"]
        lines.append("")
    return "\n".join(lines)


PAGE = REPO_ROOT / "book" / "performance.md"
#: The unit costs of the cost model (:mod:`timid.costs`, which writes them), kept here.
UNIT_COSTS = REPO_ROOT / "book" / "tables" / "unit_costs.json"
SCALING_FIGURE = Path("images") / "inference_scaling.png"


def write_page(results_file: str | os.PathLike | None = None, page: Path = PAGE) -> Path:
    """The performance page (and its scaling figure, when measured) from a results file."""
    from timid.io import atomic_path, atomic_write_text

    results = read_json(results_file or results_path())
    figure = None
    scaling = results.get("sections", {}).get("scaling")
    if scaling and "modes" in scaling:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from timid.viz.performance import plot_inference_scaling

        fig = plot_inference_scaling(scaling)
        with atomic_path(page.parent / SCALING_FIGURE) as tmp:
            fig.savefig(tmp, format="png", dpi=110)
        plt.close(fig)
        figure = SCALING_FIGURE.as_posix()
    atomic_write_text(page, render_page(results, figure) + "\n")
    return page


if __name__ == "__main__":
    print(f"wrote {write_page()}")
