"""Studies across the pipeline: ``pareto`` (run time against error of every stage on the
validation scene, ``grainheat bench pareto``) and ``representativeness`` (K and rose diagrams
versus RVE size, method §3, ``grainheat study representativeness``)."""
