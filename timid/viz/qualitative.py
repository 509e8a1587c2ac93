"""Qualitative figures: frames above synchronised scores, an animated score cursor, attention.

* :func:`plot_frames_and_scores`: a strip of frames of one video above the
  per-frame mistake probability of every model and the ground truth (the paper's
  Fig. 4);
* :func:`score_cursor_video`: the same video played with a cursor moving over the
  scores, as a WebM (:func:`video_html` embeds it in a page as a ``<video>`` with
  controls, :func:`score_cursor_gif` its animated-GIF fallback);
* :func:`temporal_attention` and :func:`plot_attention`: TIMID's learned distance
  prior ``G`` and the fused temporal attention of one video.
"""

from __future__ import annotations

import base64
import os
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch
from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter

from timid.videoio import iter_frames, open_video

COLOURS = ("tab:green", "tab:blue", "tab:orange", "tab:purple", "tab:brown", "tab:pink")
GIF_STEPS = 40  # the frames of a score-cursor GIF
VIDEO_MAX_RATE = 8.0  # a score-cursor video's most frames a second


def read_frames(path: str | os.PathLike) -> np.ndarray:
    """Every frame of a video as RGB ``(N, H, W, 3)`` uint8."""
    capture = open_video(path)
    try:
        return np.stack([frame[..., ::-1] for frame in iter_frames(capture)])
    finally:
        capture.release()


def _plot_scores(ax, scores: dict[str, np.ndarray], truth: np.ndarray, fps: float) -> None:
    times = np.arange(len(truth)) / fps
    ax.fill_between(times, 0, truth, step="post", color="tab:red", alpha=0.25,
                    label="ground truth")
    for colour, (name, probabilities) in zip(COLOURS, scores.items()):
        ax.plot(times, probabilities[: len(truth)], color=colour, lw=1.4, label=name)
    ax.set(xlim=(0, times[-1]), ylim=(-0.03, 1.03), xlabel="time (s)", ylabel="p(mistake)")
    ax.legend(fontsize=7, loc="lower left", bbox_to_anchor=(0, 1.0),  # above, off the curves
              ncols=min(4, len(scores) + 1), frameon=False)


def plot_frames_and_scores(frames: np.ndarray, scores: dict[str, np.ndarray],
                           truth: np.ndarray, fps: float, count: int = 6, title: str = "",
                           marks: dict[str, tuple[float, float]] | None = None):
    """``count`` frames evenly spread over the video above every model's frame scores.

    ``marks``: names of things to point out on every frame, at their pixel (column, row), such
    as :func:`timid.viz.dataset.object_pixels`.
    """
    at = np.linspace(0, len(frames) - 1, count + 2)[1:-1].round().astype(int)
    side = 9 / count  # inches a frame
    fig = plt.figure(figsize=(9, side + 2.6))
    grid = fig.add_gridspec(2, count, height_ratios=(side, 2.0), hspace=0.3, wspace=0.05)
    for k, index in enumerate(at):
        ax = fig.add_subplot(grid[0, k])
        ax.imshow(frames[index])
        for name, (column, row) in (marks or {}).items():
            ax.annotate(name, (column, row), xytext=(0, 7), textcoords="offset points",
                        ha="center", va="bottom", fontsize=7, color="white",
                        bbox={"facecolor": "black", "alpha": 0.55, "lw": 0, "pad": 1.0},
                        arrowprops={"arrowstyle": "-", "color": "white", "lw": 0.8})
        ax.set_axis_off()
        ax.set_title(f"{index / fps:.1f} s", fontsize=8,
                     color="tab:red" if truth[min(index, len(truth) - 1)] else "black")
    ax = fig.add_subplot(grid[1, :])
    _plot_scores(ax, scores, truth, fps)
    for index in at:
        ax.axvline(index / fps, color="grey", lw=0.6, ls=":")
    fig.suptitle(title, fontsize=10)
    return fig


def _cursor_animation(frames: np.ndarray, scores: dict[str, np.ndarray], truth: np.ndarray,
                      fps: float, picks: np.ndarray):
    """The video's frame (its time written on it, red while labelled mistake) beside every
    model's scores, a cursor at the same time; one animation step a frame of ``picks``."""
    fig, (image_ax, score_ax) = plt.subplots(1, 2, figsize=(8, 3),
                                             gridspec_kw={"width_ratios": (1, 2)})
    image = image_ax.imshow(frames[picks[0]])
    image_ax.set_axis_off()
    clock = image_ax.text(0.03, 0.96, "", transform=image_ax.transAxes, va="top", fontsize=9,
                          color="white", bbox={"facecolor": "black", "alpha": 0.6, "lw": 0})
    _plot_scores(score_ax, scores, truth, fps)
    cursor = score_ax.axvline(0, color="black", lw=1.2)
    fig.tight_layout()

    def show(index: int):
        image.set_data(frames[index])
        clock.set_text(f"{index / fps:.1f} s")
        clock.get_bbox_patch().set_facecolor("tab:red" if truth[min(index, len(truth) - 1)]
                                             else "black")
        cursor.set_xdata([index / fps, index / fps])
        return image, clock, cursor

    return fig, FuncAnimation(fig, show, frames=picks, blit=False)


def _saved(fig, animation, name: str, writer, dpi: int) -> bytes:
    with tempfile.TemporaryDirectory() as folder:
        target = Path(folder) / name
        try:
            animation.save(target, writer=writer, dpi=dpi)
        finally:
            plt.close(fig)
        return target.read_bytes()


def score_cursor_gif(frames: np.ndarray, scores: dict[str, np.ndarray], truth: np.ndarray,
                     fps: float, steps: int = GIF_STEPS, dpi: int = 60) -> bytes:
    """An animated GIF of ``steps`` frames of the video beside the scores, a cursor marking
    the current frame (the fallback of :func:`score_cursor_video`)."""
    picks = np.linspace(0, len(frames) - 1, min(steps, len(frames))).round().astype(int)
    fig, animation = _cursor_animation(frames, scores, truth, fps, picks)
    return _saved(fig, animation, "scores.gif",
                  PillowWriter(fps=max(2, round(len(picks) / 8))), dpi)


def _video_step(fps: float, max_rate: float) -> int:
    """A score-cursor video shows every k-th frame, the least k with ``fps / k <= max_rate``."""
    return max(1, int(np.ceil(fps / max_rate)))


def drawn_frames(frames: int, fps: float) -> int:
    """The figures :func:`score_cursor_video` and :func:`score_cursor_gif` draw for a video of
    ``frames`` at ``fps`` (the cost of chapter 07's players: matplotlib draws each)."""
    step = _video_step(fps, VIDEO_MAX_RATE)
    return -(-frames // step) + min(GIF_STEPS, frames)


def score_cursor_video(frames: np.ndarray, scores: dict[str, np.ndarray], truth: np.ndarray,
                       fps: float, dpi: int = 80, max_rate: float = VIDEO_MAX_RATE) -> bytes:
    """A WebM (VP9) video of the video beside the scores, a cursor on the current frame,
    playing in real time: every frame, or every k-th at ``fps / k <= max_rate``.

    Drawn by matplotlib and encoded by the ffmpeg that ships in the ``imageio-ffmpeg`` wheel,
    so no system ffmpeg is needed; WebM plays in every current browser's ``<video>``.
    """
    import imageio_ffmpeg

    step = _video_step(fps, max_rate)
    picks = np.arange(0, len(frames), step)
    fig, animation = _cursor_animation(frames, scores, truth, fps, picks)
    writer = FFMpegWriter(fps=fps / step, codec="libvpx-vp9",
                          extra_args=["-pix_fmt", "yuv420p", "-b:v", "0", "-crf", "40",
                                      "-row-mt", "1", "-deadline", "good", "-cpu-used", "5",
                                      "-threads", "1"])
    with plt.rc_context({"animation.ffmpeg_path": imageio_ffmpeg.get_ffmpeg_exe()}):
        return _saved(fig, animation, "scores.webm", writer, dpi)


def gif_html(data: bytes, alt: str) -> str:
    """An ``<img>`` holding the GIF itself (the page needs no separate file)."""
    encoded = base64.b64encode(data).decode("ascii")
    return f'<img src="data:image/gif;base64,{encoded}" alt="{alt}" style="max-width:100%">'


def video_html(webm: bytes, fallback_gif: bytes, alt: str) -> str:
    """A ``<video>`` with controls (pause, scrub) at the column's width holding the WebM
    itself, the GIF shown by a browser that plays no video."""
    encoded = base64.b64encode(webm).decode("ascii")
    return (f'<video controls muted loop playsinline preload="auto" title="{alt}" '
            f'style="width:100%;height:auto" src="data:video/webm;base64,{encoded}">'
            f"{gif_html(fallback_gif, alt)}</video>")


@torch.no_grad()
def temporal_attention(module, features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """TIMID's distance prior ``G`` and its fused attention ``(T, T)`` on one video.

    The attention is what the temporal block applies: ``sigmoid(alpha)`` times the
    global softmax plus ``1 - sigmoid(alpha)`` times the causal one, averaged over
    heads, on the first crop (only the global one for a variant without the causal
    stream). The energies are those the model computes (its own prior included,
    when it has one), captured from its ``_attend`` calls.
    """
    temporal = module.model.temporal
    if temporal is None:
        raise ValueError("this TIMID variant has no temporal block")
    captured = []
    attend = temporal._attend

    def spy(energy, allowed, v):
        captured.append((energy, allowed))
        return attend(energy, allowed, v)

    temporal._attend = spy
    try:
        crops = torch.as_tensor(np.asarray(features, dtype=np.float32)).reshape(
            -1, *np.shape(features)[-2:])[:1]
        module.eval()
        module(crops, torch.tensor([crops.shape[1]]))
    finally:
        del temporal._attend
    weights = [torch.softmax(e.masked_fill(~allowed, float("-inf")), dim=-1)
               for e, allowed in captured]
    fused = weights[0]
    if len(weights) == 2:  # the causal stream, mixed in by sigmoid(alpha)
        alpha = torch.sigmoid(temporal.alpha)
        fused = alpha * weights[0] + (1 - alpha) * weights[1]
    fused = fused[0].mean(0)
    prior = temporal.prior(crops.shape[1], crops.device)
    return prior.cpu().numpy(), fused.cpu().numpy()


def plot_attention(prior: np.ndarray, attention: np.ndarray, segment_truth: np.ndarray,
                   gamma: float, beta: float, title: str = ""):
    """The learned distance prior and one video's temporal attention, mistake segments marked."""
    fig, (left, right) = plt.subplots(1, 2, figsize=(9, 4))
    shown = left.imshow(prior, cmap="viridis")
    left.set(title=f"distance prior G (gamma={gamma:.3f}, beta={beta:.3f})",
             xlabel="key segment j", ylabel="query segment i")
    fig.colorbar(shown, ax=left, fraction=0.046)
    shown = right.imshow(attention, cmap="magma")
    right.set(title="fused temporal attention", xlabel="key segment j")
    fig.colorbar(shown, ax=right, fraction=0.046)
    for ax in (left, right):
        marked = np.flatnonzero(segment_truth)
        ax.scatter(marked, np.full(len(marked), -0.8), marker="s", s=10, color="tab:red",
                   clip_on=False, label="mistake segment")
    right.legend(fontsize=7, loc="lower right")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig
