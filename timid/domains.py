"""The test domains a model is scored on, whichever source the videos come from.

A generated dataset's (:data:`timid.manifest.DOMAINS`: simulated, and the shifted domain
that stands in for real videos) and the authors' release's real robot videos
(:data:`REAL_DOMAIN`, :mod:`timid.release`).
"""

from __future__ import annotations

from timid.manifest import DOMAINS as MANIFEST_DOMAINS

REAL_DOMAIN = "real"  # the test domain of the release's ``_real`` benchmarks
TEST_DOMAINS = (*MANIFEST_DOMAINS, REAL_DOMAIN)
