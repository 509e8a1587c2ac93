"""Pseudo-mistakes made from a normal video's segment features, blind to what they show.

A time-dependent mistake is either something done in the wrong order or two things
done at once. From a normal video of ``L`` valid segments ``x_0 .. x_{L-1}``:

* ``reorder``: rotate the video at a cut ``c`` drawn in ``[L/4, 3L/4]``:
  ``x_c .. x_{L-1}, x_0 .. x_{c-1}``, so what came late now comes first;
* ``overlap``: over a window of ``w = max(1, L // 4)`` segments at ``a``, mix in the
  window at another place ``b`` of the same video (``|a - b| >= w``):
  ``x'_{a+i} = (x_{a+i} + x_{b+i}) / 2``, two moments of the execution at once.

Neither looks at labels, traces or the task: the video is known to be normal, and
the edit is what makes it a (pseudo) mistake. Padded steps stay as they are.
"""

from __future__ import annotations

import torch

KIND_NAMES = ("reorder", "overlap")


def reorder(x: torch.Tensor, length: int, cut: int) -> torch.Tensor:
    """``(T, D)`` with its first ``length`` steps rotated left by ``cut``."""
    out = x.clone()
    out[:length] = torch.cat([x[cut:length], x[:cut]])
    return out


def overlap(x: torch.Tensor, start: int, source: int, width: int) -> torch.Tensor:
    """``(T, D)`` with steps ``[start, start + width)`` averaged with ``[source, source + width)``."""
    out = x.clone()
    out[start:start + width] = (x[start:start + width] + x[source:source + width]) / 2
    return out


def _draw(low: int, high: int, generator: torch.Generator | None) -> int:
    """An integer uniform in ``[low, high]``."""
    return int(torch.randint(low, high + 1, (), generator=generator))


def pseudo_mistake(x: torch.Tensor, length: int, kind: str,
                   generator: torch.Generator | None = None) -> torch.Tensor:
    """One pseudo-mistake of ``kind`` from a normal video's ``(T, D)`` features.

    A video of fewer than 2 valid segments has nothing to reorder or overlap and is
    returned as a copy.
    """
    if kind not in KIND_NAMES:
        raise ValueError(f"unknown pseudo-mistake {kind!r} (choose from: {', '.join(KIND_NAMES)})")
    if length < 2:
        return x.clone()
    if kind == "reorder":
        low = max(1, -(-length // 4))
        return reorder(x, length, _draw(low, max(low, (3 * length) // 4), generator))
    width = max(1, length // 4)
    start = _draw(0, length - width, generator)
    # the source window starts at least `width` away from `start`, inside the video
    choices = [b for b in range(length - width + 1) if abs(b - start) >= width]
    if not choices:  # length < 2 * width: cannot happen for width = length // 4, kept safe
        return x.clone()
    source = choices[_draw(0, len(choices) - 1, generator)]
    return overlap(x, start, source, width)


def pseudo_mistakes(features: torch.Tensor, lengths: torch.Tensor, kinds: tuple[str, ...],
                    generator: torch.Generator | None = None) -> torch.Tensor:
    """A pseudo-mistake of each video of a padded batch ``(B, T, D)``, each of a kind drawn
    uniformly from ``kinds``."""
    out = []
    for x, length in zip(features, lengths.tolist()):
        kind = kinds[_draw(0, len(kinds) - 1, generator)]
        out.append(pseudo_mistake(x, int(length), kind, generator))
    return torch.stack(out)
