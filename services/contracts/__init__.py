"""Contracts several layers share, as leaves that import nothing else of grainheat:
``card`` (the model card and validity region), ``wire`` (the inference API's media type,
columns and binary encoding, numpy only), ``errors`` (:class:`ParameterError` and pydantic's
error in one line), ``limits`` (default resource bounds) and ``result_row`` (the typed row of
an RVE result in the database)."""
