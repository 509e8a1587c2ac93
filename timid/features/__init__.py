"""Feature extraction: 16-frame segments, video backbones, prompt encoders, cache."""
