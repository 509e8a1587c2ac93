"""Dataset creation: plans, the PyBullet world, motion, cameras and the generator.

Entry point: :func:`timid.sim.generate.generate_dataset`. Modules: ``config`` (the
datasets' settings), ``bullet`` (PyBullet, imported once), ``layouts``
(arena and object layouts), ``objects`` (the lion and the ball, placed by
their meshes), ``plans`` (the generic plan sampler and the trace classifier),
``motion`` (A* navigation, differential drive, propositions), ``propositions``
(their names: some robot, one robot, two robots at an object), ``world``
(PyBullet scene), ``record`` (cameras, sensor model, MP4), ``episodes``
(episode list, seeds, splits, config checks), ``committed`` (committed
``data_manifests/``), ``probe`` (the order-free probe). Figures live in
:mod:`timid.viz.dataset`.
"""
