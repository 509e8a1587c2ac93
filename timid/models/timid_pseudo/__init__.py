"""TIMID trained on normal videos only, with mistakes synthesised from them (:mod:`.synthesis`)
as the mistake videos of its own loss (:mod:`.lightning_model`)."""
