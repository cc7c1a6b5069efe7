"""RVEs and packings (method §3, §6): ``protocol`` (``RveSpec``, ``run_rve``: place, compress,
relax, homogenize), ``homogenize`` / ``hull`` / ``classify`` (η, F by Eq. 12, K by Eq. 17),
``subregions`` (``homogenize_subregions``), ``packing`` (``PackingSpec``, ``make_packing``,
``load_packing``: the validation box), ``heating`` (``solve_heat``: a packing heated on its
frozen contact network), ``h5`` (the RVE file), ``runner`` and ``bench``."""
