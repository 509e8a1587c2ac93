"""Qualitative figures: frames above synchronised scores, an animated score cursor, attention.

* :func:`plot_frames_and_scores`: a strip of frames of one video above the
  per-frame mistake probability of every model and the ground truth (the paper's
  Fig. 4);
* :func:`score_cursor_gif`: the same video played with a cursor moving over the
  scores, as an animated GIF (:func:`gif_html` embeds it in a page);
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
from matplotlib.animation import FuncAnimation, PillowWriter

from timid.videoio import iter_frames, open_video

COLOURS = ("tab:green", "tab:blue", "tab:orange", "tab:purple", "tab:brown", "tab:pink")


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


def plot_frames_and_scores(frames: np.ndarray, scores: dict[str, np.ndarray],
                           truth: np.ndarray, fps: float, count: int = 6, title: str = ""):
    """``count`` frames evenly spread over the video above every model's frame scores."""
    at = np.linspace(0, len(frames) - 1, count + 2)[1:-1].round().astype(int)
    fig = plt.figure(figsize=(9, 4.2))
    grid = fig.add_gridspec(2, count, height_ratios=(1, 1.3), hspace=0.35, wspace=0.05)
    for k, index in enumerate(at):
        ax = fig.add_subplot(grid[0, k])
        ax.imshow(frames[index])
        ax.set_axis_off()
        ax.set_title(f"{index / fps:.1f} s", fontsize=8,
                     color="tab:red" if truth[min(index, len(truth) - 1)] else "black")
    ax = fig.add_subplot(grid[1, :])
    _plot_scores(ax, scores, truth, fps)
    for index in at:
        ax.axvline(index / fps, color="grey", lw=0.6, ls=":")
    ax.legend(fontsize=7, loc="upper left", ncols=min(4, len(scores) + 1))
    fig.suptitle(title, fontsize=10)
    return fig


def score_cursor_gif(frames: np.ndarray, scores: dict[str, np.ndarray], truth: np.ndarray,
                     fps: float, steps: int = 40, dpi: int = 60) -> bytes:
    """An animated GIF of the video beside the scores, a cursor marking the current frame."""
    fig, (image_ax, score_ax) = plt.subplots(1, 2, figsize=(8, 3),
                                             gridspec_kw={"width_ratios": (1, 2)})
    picks = np.linspace(0, len(frames) - 1, min(steps, len(frames))).round().astype(int)
    image = image_ax.imshow(frames[picks[0]])
    image_ax.set_axis_off()
    _plot_scores(score_ax, scores, truth, fps)
    score_ax.legend(fontsize=7, loc="upper left")
    cursor = score_ax.axvline(0, color="black", lw=1.2)
    fig.tight_layout()

    def show(index: int):
        image.set_data(frames[index])
        cursor.set_xdata([index / fps, index / fps])
        return image, cursor

    animation = FuncAnimation(fig, show, frames=picks, blit=False)
    with tempfile.TemporaryDirectory() as folder:
        target = Path(folder) / "scores.gif"
        animation.save(target, writer=PillowWriter(fps=max(2, round(len(picks) / 8))), dpi=dpi)
        plt.close(fig)
        return target.read_bytes()


def gif_html(data: bytes, alt: str) -> str:
    """An ``<img>`` holding the GIF itself (the page needs no separate file)."""
    encoded = base64.b64encode(data).decode("ascii")
    return f'<img src="data:image/gif;base64,{encoded}" alt="{alt}" style="max-width:100%">'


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
