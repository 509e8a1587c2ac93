"""Figures of chapter 08: one video scored under two rules, side by side."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np


def plot_two_rules(example, title: str = ""):
    """One panel per task: the model's frame probability under that task's prompts against
    the frames where that task's mistake holds (from the trace), and whether the execution
    satisfies the task (:class:`timid.experiments.multitask.TwoRules`)."""
    tasks = list(example.scores)
    fig, axes = plt.subplots(1, len(tasks), figsize=(4.6 * len(tasks), 2.8), sharey=True,
                             squeeze=False)
    for ax, task in zip(axes[0], tasks):
        probs, truth = example.scores[task], np.asarray(example.labels[task])
        x = np.arange(len(probs)) / example.fps
        ax.fill_between(x, 0, truth, step="post", color="tab:red", alpha=0.25,
                        label="mistake frames")
        ax.plot(x, probs, color="tab:green", label="p(mistake)")
        verdict = "satisfied" if example.satisfied[task] else "broken"
        ax.set(ylim=(-0.05, 1.05), xlabel="time (s)", title=f"{task} prompts: rule {verdict}")
    axes[0, 0].set_ylabel("probability")
    axes[0, 0].legend(fontsize=8, loc="upper left")
    fig.suptitle(title or f"{example.key} (from the {example.own_task} dataset)", fontsize=10)
    fig.tight_layout()
    return fig
