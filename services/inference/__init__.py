"""The inference service (FastAPI + onnxruntime): ``app.create_app`` assembles it, ``routes``
(one router) and ``deps`` (``ServiceDep``, ``ModelDep``, the token checks) serve the model card,
health and admin, ``route.ConductivityRoute`` is the raw hot path of ``POST
/v1/conductivity``, ``surrogate.Surrogate`` the onnxruntime model, ``model_holder`` its atomic
swap, ``registry.choose_model`` which model to serve, ``settings.ServiceSettings`` the typed
settings, ``launch.start_service`` a server on a free loopback port."""
