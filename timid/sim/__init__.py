"""Dataset creation: plans, the PyBullet world, motion, cameras and the generator.

Entry point: :func:`timid.sim.generate.generate_dataset`. Modules: ``layouts``
(arena and object layouts), ``plans`` (multi-robot action plans),
``motion`` (A* navigation, differential drive, propositions), ``world``
(PyBullet scene), ``record`` (cameras, sensor model, MP4), ``episodes``
(episode list, seeds, splits), ``recipes`` (committed ``data_manifests/``),
``show`` (figures of notebook 01).
"""
