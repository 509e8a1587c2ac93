"""TIMID: time-dependent mistake detection in videos of robot executions.

The library behind the book: dataset creation (:mod:`timid.sim`), features
(:mod:`timid.features`), the model and its training (:mod:`timid.model`,
:mod:`timid.lit`), metrics and figures. Notebooks import it and hold no logic.
"""

__version__ = "0.1.0"
