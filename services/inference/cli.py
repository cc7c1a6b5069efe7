"""``grainheat serve``: start the inference service (uvicorn).

Every setting of :class:`.settings.ServiceSettings` is a flag here and an environment
variable (``GRAINHEAT_<NAME>``); a flag wins over the environment, which wins over the
default. The tokens come from the environment only (a flag would show in ``ps``).
"""
from __future__ import annotations

import argparse
import logging
from pathlib import Path

from pydantic import ValidationError

from grainheat.services.contracts.errors import ParameterError, describe_validation_error

from .flags import TUNABLE  # plain data: no pydantic-settings at registration


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="the inference service (FastAPI + onnxruntime)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.set_defaults(func=cmd_serve)
    p.add_argument("--model", type=Path, default=None,
                   help="the .onnx file (default: the newest model in the database, else the "
                        "shipped db/data/surrogate.onnx)")
    p.add_argument("--db", type=Path, default=None,
                   help="the database: its newest model is served by default, and a reload by "
                        "sha256 looks models up in it (default: the shipped database)")
    for name, (kind, default, help_text) in TUNABLE.items():
        flag = "--" + name.replace("_", "-")
        text = f"{help_text} (default {default}; env GRAINHEAT_{name.upper()})"
        if kind is bool:
            p.add_argument(flag, action=argparse.BooleanOptionalAction, default=None, help=text)
        else:
            p.add_argument(flag, type=kind, default=None, help=text)


def cmd_serve(args: argparse.Namespace) -> dict:
    # Imported when the command runs: registering it (``grainheat --help``) must not load the
    # web stack, pydantic-settings, onnxruntime, numba or h5py, and without the serve extra
    # the command says what is missing instead of failing at import.
    try:
        import uvicorn

        from .app import create_app
        from .http_guard import guarded_protocol
        from .settings import ServiceSettings
    except ImportError as err:
        raise ParameterError(f"grainheat serve needs the serve extra ({err.name} is missing): "
                             "pip install 'grainheat[serve]'") from None
    from .registry import choose_model  # the database's store: h5py
    from .surrogate import Surrogate  # numba and onnxruntime

    given = {name: getattr(args, name) for name in TUNABLE if getattr(args, name) is not None}
    try:
        settings = ServiceSettings.from_env(model_path=choose_model(args.model, args.db),
                                            db_path=args.db, **given)
    except ValidationError as err:
        raise ParameterError(describe_validation_error(ServiceSettings, err)) from None
    Surrogate(settings.model_path)  # refuse a bad model before binding the port
    if settings.access_log:
        handler = logging.StreamHandler()
        access = logging.getLogger("grainheat.access")
        access.addHandler(handler)
        access.setLevel(logging.INFO)
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port,
                http=guarded_protocol(settings.header_timeout),
                timeout_keep_alive=settings.keep_alive_timeout,
                limit_concurrency=settings.limit_concurrency,
                timeout_graceful_shutdown=settings.graceful_timeout,
                log_level="warning", access_log=False)
    return {}
