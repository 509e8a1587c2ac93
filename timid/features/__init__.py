"""Feature extraction: 16-frame segments, video backbones, prompt encoders, cache.

Modules: :mod:`~timid.features.config` (the stage's settings, a profile's ``features``),
:mod:`~timid.features.segments` (the segment rule), :mod:`~timid.features.video`
(decoding segments), :mod:`~timid.features.crops`, :mod:`~timid.features.backbones`,
:mod:`~timid.features.trace` (perfect perception: segments from the simulated trace),
:mod:`~timid.features.propositions` (the propositions read from the pixels by probes fitted on
the train split), :mod:`~timid.features.prompts`, :mod:`~timid.features.pretrained` (locating
``transformers`` weights), :mod:`~timid.features.cache` (the on-disk cache and its one reader) and
:mod:`~timid.features.distributed` (Lightning ``Trainer.predict`` over shards); their
figures are in :mod:`timid.viz.features`.
"""
