"""The typed HTTP client of the inference API: ``client.ConductivityClient`` and
``AsyncConductivityClient`` (httpx; numpy in and out; no numba, no onnxruntime), and ``bench``
(``grainheat bench serve``)."""
