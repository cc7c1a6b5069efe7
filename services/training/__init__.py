"""The surrogate from the database (method §4): ``job.run_training`` (split, fit, ONNX export,
card, registration), ``dataset`` (``split_by_rve``, R² of Eq. 19), ``model.SurrogateNet`` (the
2–16–2 network, torch), ``train``, ``export`` (ONNX and its parity check), ``onnx_predictor``
and ``baselines`` (Delaunay and quadratic). Torch is imported here only."""
