"""The PEL4VAD network: adjacency, window, attention, causal classifier, initialisation, MIL, the
KL term, smoothing; the source's formulas (``layers.py``, ``utils.py``, ``model.py``) in numpy."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from torch import nn

from timid.models.pel4vad.config import PEL4VADConfig
from timid.models.pel4vad.torch_model import (
    PEL4VAD,
    DistanceAdjacency,
    attention_pooled_features,
    mil_bce,
    prompt_alignment_loss,
    smooth_scores,
    valid_steps,
    window_mask,
)


def small(**kwargs) -> PEL4VADConfig:
    return PEL4VADConfig(**(dict(feature_dim=16, text_dim=8, hidden_dim=8, out_dim=6, kernel=3,
                                 window=3) | kwargs))


def test_distance_adjacency_by_hand():
    g = DistanceAdjacency(gamma=0.6, bias=0.2)(3).detach().numpy()
    # exp(-|0.6 d^2 - 0.2|) for d = 0, 1, 2
    expected = np.exp(-np.abs(0.6 * np.array([[0, 1, 4], [1, 0, 1], [4, 1, 0]]) - 0.2))
    np.testing.assert_allclose(g, expected, rtol=1e-6)


def test_window_mask_covers_the_window_around_each_step():
    np.testing.assert_array_equal(window_mask(4, 3).int().numpy(),
                                  [[1, 1, 0, 0], [1, 1, 1, 0], [0, 1, 1, 1], [0, 0, 1, 1]])
    # an even window reaches one step further back than forward (offsets -2..1)
    assert window_mask(5, 4)[2].int().tolist() == [1, 1, 1, 1, 0]


def softmax(e):
    e = np.exp(e - e.max(-1, keepdims=True))
    return e / e.sum(-1, keepdims=True)


def test_temporal_context_aggregation_against_the_source_in_numpy():
    # layers.py TCA: g_map = QK^T / sqrt(dim_k) + adj (dim_k the hidden width), l_map the same
    # limited to the window, alpha mix, power norm, F.normalize's dim=1 (over time), then o
    torch.manual_seed(0)
    config = small(feature_dim=16, hidden_dim=4, window=3, gamma=0.3, bias=0.5)
    tca = PEL4VAD(config).context.eval()
    with torch.no_grad():
        tca.alpha.fill_(0.4)
    x = np.random.default_rng(3).normal(size=(6, 16))
    w = {k: v.detach().double().numpy() for k, v in tca.state_dict().items()}
    q, k, v = (x @ w[f"{n}.weight"].T + w[f"{n}.bias"] for n in "qkv")
    i = np.arange(6)
    adj = np.exp(-np.abs(0.3 * (i[:, None] - i[None, :]) ** 2 - 0.5))
    g_map = q @ k.T / math.sqrt(4) + adj
    window = np.abs(i[:, None] - i[None, :]) <= 1  # get_mask: win_size 3 around each step
    l_map = np.where(window, g_map, -1e9)
    alpha = 1 / (1 + math.exp(-0.4))
    tmp = alpha * softmax(g_map) @ v + (1 - alpha) * softmax(l_map) @ v
    tmp = np.sqrt(np.maximum(tmp, 0)) - np.sqrt(np.maximum(-tmp, 0))
    tmp = tmp / np.maximum(np.linalg.norm(tmp, axis=0, keepdims=True), 1e-12)
    want = tmp @ w["o.weight"].T + w["o.bias"]
    with torch.no_grad():
        got = tca(torch.tensor(x[None], dtype=torch.float32), valid_steps(torch.tensor([6]), 6))
    np.testing.assert_allclose(got[0].double().numpy(), want, rtol=1e-4, atol=1e-5)
    wide = np.where(window, q @ k.T / math.sqrt(16) + adj, -1e9)  # 1/sqrt(D) would differ
    assert np.abs(softmax(wide) - softmax(l_map)).max() > 1e-2


def test_weights_are_xavier_and_biases_keep_their_default():
    # model.py weight_init: xavier_uniform_ on every Conv/Linear weight, the bias fill commented out
    torch.manual_seed(0)
    model = PEL4VAD(PEL4VADConfig(feature_dim=128, text_dim=64, hidden_dim=32, out_dim=48,
                                  kernel=3))
    layers = [m for m in model.modules() if isinstance(m, (nn.Linear, nn.Conv1d)) and m.bias is not None]
    assert len(layers) == 7  # q, k, v, o, linear1, linear2, the classifier
    scaled = []
    for layer in layers:
        weight = layer.weight.detach().numpy()
        receptive = weight[0, 0].size if weight.ndim == 3 else 1
        fan_in, fan_out = weight.shape[1] * receptive, weight.shape[0] * receptive
        bound = math.sqrt(6 / (fan_in + fan_out))
        assert np.abs(weight).max() <= bound
        if weight.size > 1000:
            assert abs(weight.std() / (bound / math.sqrt(3)) - 1) < 0.1
        scaled.append(layer.bias.detach().numpy() * math.sqrt(fan_in))  # uniform(+-1/sqrt(fan_in))
    scaled = np.concatenate(scaled)
    assert np.abs(scaled).max() <= 1 and abs(np.abs(scaled).mean() - 0.5) < 0.05


def test_causal_classifier_ignores_the_future():
    torch.manual_seed(0)
    model = PEL4VAD(small(kernel=3)).eval()
    embedded = torch.randn(1, 6, 10)
    changed = embedded.clone()
    changed[..., 6:] = torch.randn(1, 6, 4)  # the future of step 5
    base, other = model.classify(embedded), model.classify(changed)
    torch.testing.assert_close(base[:, :6], other[:, :6])
    assert not torch.allclose(base[:, 6:], other[:, 6:])
    older = embedded.clone()
    older[..., 2] += 5.0  # outside the 3-step receptive field of step 5 (steps 3..5)
    torch.testing.assert_close(model.classify(older)[:, 5], base[:, 5])


def test_padding_changes_nothing_on_valid_steps():
    torch.manual_seed(0)
    model = PEL4VAD(small()).eval()
    short, long = torch.randn(1, 5, 16), torch.randn(1, 8, 16)
    batch = torch.zeros(2, 8, 16)
    batch[0, :5], batch[1] = short[0], long[0]
    together = model(batch, torch.tensor([5, 8]))
    alone = model(short, torch.tensor([5]))
    torch.testing.assert_close(together.probabilities[0, :5], alone.probabilities[0])
    torch.testing.assert_close(together.video_features[0, :5], alone.video_features[0])
    assert torch.all(together.probabilities[0, 5:] == 0)
    assert together.video_features.shape == (2, 8, 8)  # D/2


def test_mil_bce_by_hand():
    probabilities = torch.tensor([[0.2, 0.9, 0.4, 0.0], [0.1, 0.3, 0.6, 0.8]])
    lengths, labels = torch.tensor([3, 4]), torch.tensor([0, 1])
    # normal video: max of its 3 steps = 0.9; mistake video: k = 4 // 16 + 1 = 1 -> 0.8
    expected = -(math.log(1 - 0.9) + math.log(0.8)) / 2
    assert float(mil_bce(probabilities, lengths, labels)) == pytest.approx(expected, rel=1e-5)
    long = torch.linspace(0, 1, 40)[None]
    # T = 40: k = 40 // 16 + 1 = 3, the top three are 39/39, 38/39 and 37/39
    expected_long = -math.log((39 + 38 + 37) / (3 * 39))
    assert float(mil_bce(long, torch.tensor([40]), torch.tensor([1]))) == pytest.approx(
        expected_long, rel=1e-5)


def test_attention_pooling_by_hand():
    p = np.array([[0.1, 0.9, 0.5]])
    features = np.array([[[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]])
    anomaly, normal = attention_pooled_features(torch.tensor(p), torch.tensor(features),
                                                torch.tensor([2]))
    a = np.exp(10 * p[0, :2]) - 1
    n = np.exp(10 * (1 - p[0, :2])) - 1
    np.testing.assert_allclose(anomaly.numpy()[0], (a / a.sum()) @ features[0, :2], rtol=1e-6)
    np.testing.assert_allclose(normal.numpy()[0], (n / n.sum()) @ features[0, :2], rtol=1e-6)


def test_prompt_alignment_loss_against_numpy():
    torch.manual_seed(0)
    model = PEL4VAD(small(feature_dim=16, text_dim=8))  # D/2 == text_dim: no projection
    output = model(torch.randn(3, 5, 16), torch.tensor([5, 4, 5]))
    prompts = torch.randn(2, 8)
    labels = torch.tensor([0, 1, 1])
    loss = prompt_alignment_loss(model, output, torch.tensor([5, 4, 5]), labels, prompts).item()

    # utils.py get_cas, on the valid steps: abn = L1norm(exp(10 p) - 1), nor = L1norm(exp(10 (1 - p))
    # - 1); a normal video gives its abn-pooled feature with token 0, a mistake video its
    # abn-pooled one with token 1 and its nor-pooled one with token 0
    p = output.probabilities.detach().double().numpy()
    features = output.video_features.detach().double().numpy()
    video, classes = [], []
    for b, (n, label) in enumerate(zip((5, 4, 5), labels.tolist())):
        abn, nor = np.exp(10 * p[b, :n]) - 1, np.exp(10 * (1 - p[b, :n])) - 1
        video.append(abn / abn.sum() @ features[b, :n])
        classes.append(label)
        if label:
            video.append(nor / nor.sum() @ features[b, :n])
            classes.append(0)
    video, classes = np.array(video), np.array(classes)
    assert classes.tolist() == [0, 1, 0, 1, 0]
    unit = lambda x: x / np.linalg.norm(x, axis=1, keepdims=True)  # noqa: E731
    logits = (1 / 0.09) * unit(video) @ unit(prompts.numpy()[classes]).T
    log_p = logits - np.log(np.exp(logits).sum(1, keepdims=True))
    same = (classes[:, None] == classes[None, :]) * 10.0
    target = np.exp(same) / np.exp(same).sum(1, keepdims=True)
    expected = (target * (np.log(target) - log_p)).sum() / len(video)
    assert loss == pytest.approx(expected, rel=1e-4)


def test_smoothing_on_a_planted_profile():
    scores = torch.tensor([0.0, 0.0, 3.0, 0.0, 0.0, 6.0])
    # sliding window of 3 starting at each step, zeros past the end
    np.testing.assert_allclose(smooth_scores(scores, 3, "slide").numpy(), [1, 1, 1, 2, 2, 2])
    blocks = torch.tensor([1.0, 3.0, 5.0, 7.0, 9.0])
    # blocks of 2: (1, 3), (5, 7), (9, 0-padding)
    np.testing.assert_allclose(smooth_scores(blocks, 2, "fixed").numpy(), [2, 2, 6, 6, 4.5])
    assert smooth_scores(blocks, 2, "none") is blocks


def test_bad_configuration_is_named():
    with pytest.raises(ValueError, match="unknown smoothing 'box'"):
        small(smoothing="box")
    with pytest.raises(ValueError, match="features must be"):
        PEL4VAD(small())(torch.zeros(1, 3, 5), torch.tensor([3]))
