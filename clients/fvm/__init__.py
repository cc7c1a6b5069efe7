"""The macroscale finite-volume solver (method §5) and its online coupling: ``scene``
(``Scene``, ``load_scene``: the TOML format), ``simulation.run_scene``, ``solver``
(``TransientSolver``, ``solve_steady``), ``coupling`` (``OnlineCoupling`` and the
conductivity providers), ``grid.Grid``, ``operators``, ``maximum_principle``, ``output``."""
