"""Qualitative figures: the frame strip with scores, the cursor video and its GIF, TIMID's
attention."""

from __future__ import annotations

import io
import re

import numpy as np
import pytest
import torch
from PIL import Image

from timid.models.timid.config import TIMIDConfig, variant_config
from timid.models.timid.lightning_model import TIMIDModule
from timid.viz import qualitative
from timid.viz.qualitative import (
    drawn_frames,
    gif_html,
    plot_attention,
    plot_frames_and_scores,
    score_cursor_gif,
    score_cursor_video,
    temporal_attention,
    video_html,
)


def video(n=48, size=16):
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 255, size=(n, size, size, 3), dtype=np.uint8)
    truth = np.zeros(n, dtype=np.uint8)
    truth[16:32] = 1
    return frames, truth


def test_frame_strip_has_one_panel_per_frame_and_one_curve_per_model():
    frames, truth = video()
    scores = {"a": np.linspace(0, 1, 48), "b": np.full(48, 0.3)}
    fig = plot_frames_and_scores(frames, scores, truth, fps=8, count=4)
    assert len(fig.axes) == 5
    assert [line.get_label() for line in fig.axes[-1].get_lines()][:2] == ["a", "b"]


def test_cursor_gif_is_an_animation_with_the_requested_steps():
    frames, truth = video()
    data = score_cursor_gif(frames, {"a": np.linspace(0, 1, 48)}, truth, fps=8, steps=12, dpi=30)
    image = Image.open(io.BytesIO(data))
    assert image.format == "GIF" and image.n_frames == 12
    assert gif_html(data, "x").startswith('<img src="data:image/gif;base64,R0lGOD')


def decoded(webm: bytes, tmp_path) -> tuple[list[np.ndarray], float]:
    import cv2

    path = tmp_path / "cursor.webm"
    path.write_bytes(webm)
    capture = cv2.VideoCapture(str(path))
    rate, frames = capture.get(cv2.CAP_PROP_FPS), []
    while (got := capture.read())[0]:
        frames.append(got[1][..., ::-1])  # BGR -> RGB
    capture.release()
    return frames, rate


def test_cursor_video_plays_in_real_time_with_the_clock_red_exactly_on_mistake_frames(tmp_path):
    n, fps = 48, 16
    frames = np.full((n, 32, 32, 3), 128, dtype=np.uint8)  # grey: only the clock can be red
    truth = np.zeros(n, dtype=np.uint8)
    truth[16:32] = 1
    webm = score_cursor_video(frames, {"a": np.linspace(0, 1, n)}, truth, fps=fps, dpi=40,
                              max_rate=8)
    shown, rate = decoded(webm, tmp_path)
    assert len(shown) == n // 2 and rate == pytest.approx(8)  # every 2nd frame at 8/s: 3 s
    picks = np.arange(0, n, 2)
    for frame, index in zip(shown, picks):
        left = frame[:, : frame.shape[1] // 3].astype(int)  # the video's panel, not the scores
        red = ((left[..., 0] > 150) & (left[..., 1] < 110) & (left[..., 2] < 110)).sum()
        assert (red > 20) == bool(truth[index]), f"frame {index}: {red} red pixels"
    html = video_html(webm, score_cursor_gif(frames, {"a": np.linspace(0, 1, n)}, truth, fps,
                                             steps=4, dpi=20), "clip")
    assert re.match(r'<video controls [^>]*src="data:video/webm;base64,', html)
    assert '<img src="data:image/gif' in html and html.endswith("</video>")  # the fallback


@pytest.mark.parametrize("n, fps", [(48, 16), (50, 10), (20, 8), (160, 8)])
def test_drawn_frames_counts_the_figures_both_players_draw(n, fps, monkeypatch):
    drawn = []
    monkeypatch.setattr(qualitative, "_cursor_animation",
                        lambda frames, scores, truth, rate, picks: drawn.append(len(picks)) or 1 / 0)
    frames, truth = video(n, size=8)
    for player in (score_cursor_video, score_cursor_gif):
        with pytest.raises(ZeroDivisionError):
            player(frames, {"a": np.zeros(n)}, truth, fps)
    assert drawn_frames(n, fps) == sum(drawn)
    assert drawn[0] == -(-n // -(-fps // 8)) and drawn[1] == min(40, n)


@pytest.fixture
def module():
    torch.manual_seed(0)
    return TIMIDModule(TIMIDConfig(feature_dim=8, text_dim=4, dropout=0.0), task="mutex").eval()


def test_attention_is_the_alpha_mix_of_a_global_and_a_causal_softmax(module):
    features = np.random.default_rng(1).normal(size=(6, 8)).astype(np.float32)
    temporal = module.model.temporal
    with torch.no_grad():
        temporal.alpha.fill_(-50.0)  # causal stream only
    prior, attention = temporal_attention(module, features)
    steps = np.arange(6)
    expected_prior = np.exp(-np.abs(temporal.gamma.item() * (steps[:, None] - steps) ** 2
                                    + temporal.beta.item()))
    np.testing.assert_allclose(prior, expected_prior, rtol=1e-5)
    np.testing.assert_allclose(attention.sum(1), 1.0, rtol=1e-5)
    assert np.allclose(np.triu(attention, 1), 0.0)  # nothing from the future
    with torch.no_grad():
        temporal.alpha.fill_(50.0)  # global stream only: the future is seen
    assert np.triu(temporal_attention(module, features)[1], 1).sum() > 0.1
    fig = plot_attention(prior, attention, np.array([0, 1, 1, 0, 0, 0]), 0.08, 0.2)
    assert len(fig.axes) == 4


def test_attention_restores_the_model(module):
    features = np.zeros((1, 5, 8), dtype=np.float32)
    temporal_attention(module, features)
    assert "_attend" not in vars(module.model.temporal)


def variant_attention(variant, steps):
    torch.manual_seed(0)
    config = variant_config(variant, TIMIDConfig(feature_dim=8, text_dim=4, dropout=0.0))
    module = TIMIDModule(config, task="mutex").eval()
    return temporal_attention(module, np.random.default_rng(2).normal(size=(steps, 8)).astype(np.float32))


def test_without_the_causal_stream_the_attention_is_the_global_softmax():
    _, attention = variant_attention("no_causal", 5)
    np.testing.assert_allclose(attention.sum(1), 1.0, rtol=1e-5)
    assert np.triu(attention, 1).sum() > 0.1


def test_without_the_distance_prior_the_prior_picture_is_zero():
    prior, attention = variant_attention("no_prior", 4)
    assert prior.shape == (4, 4) and not prior.any()
    np.testing.assert_allclose(attention.sum(1), 1.0, rtol=1e-5)


def test_named_objects_are_marked_where_the_renderer_draws_them():
    """The intro's marks: at the pixel object_pixels gives, the top view shows the ball green and
    the lion orange (rendered here, robots out of sight)."""
    from timid.sim.layouts import LAYOUTS
    from timid.sim.record import Renderer
    from timid.sim.world import World
    from timid.viz.dataset import object_pixels

    for layout in range(len(LAYOUTS)):
        marks = object_pixels(layout, "top", 160)
        with World(LAYOUTS[layout], 1) as world:
            world.set_robot_poses(np.array([[5.0, 5.0, 0.0]]))
            image = Renderer(world, 160).render("top").astype(int)
        (lc, lr), (bc, br) = marks["lion"], marks["ball"]
        red, green, blue = image[int(lr) - 2:int(lr) + 3, int(lc) - 2:int(lc) + 3].reshape(-1, 3).mean(0)
        assert red > green > blue, f"layout {layout}: the lion's mark is not on orange"
        red, green, blue = image[int(br) - 2:int(br) + 3, int(bc) - 2:int(bc) + 3].reshape(-1, 3).mean(0)
        assert green > max(red, blue) + 50, f"layout {layout}: the ball's mark is not on green"
    fig = plot_frames_and_scores(np.zeros((48, 160, 160, 3), np.uint8), {}, np.zeros(48), 8,
                                 count=4, marks=marks)
    assert [t.get_text() for t in fig.axes[0].texts] == ["lion", "ball"]
