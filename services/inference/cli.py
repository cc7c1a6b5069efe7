"""``grainheat serve``: start the inference service (uvicorn)."""
from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="the inference service (FastAPI + onnxruntime)")
    p.add_argument("--model", type=Path, default=None,
                   help="the .onnx file (default: the newest model in the database, else the "
                        "shipped db/data/surrogate.onnx)")
    p.add_argument("--db", type=Path, default=None)
    p.add_argument("--host", default="127.0.0.1",
                   help="bind address (anything but loopback needs GRAINHEAT_API_TOKEN)")
    p.add_argument("--port", type=int, default=8000)
    p.add_argument("--max-items", type=int, default=1_000_000)
    p.set_defaults(func=cmd_serve)


def choose_model(model: Path | None, db: Path | None) -> Path:
    if model is not None:
        return model
    from grainheat.db.store import Store, default_db_path

    path = db or default_db_path()
    if Path(path).exists():
        with Store(path) as store:
            models = store.models()
        for row in models:  # newest first; files are relative to the database's folder
            candidate = Path(path).parent / row["file"]
            if candidate.exists():
                return candidate
    from .surrogate import default_model_path

    return default_model_path()


def cmd_serve(args: argparse.Namespace) -> dict:
    import uvicorn
    from pydantic import ValidationError

    from grainheat.services.dem.params import ParameterError, describe_validation_error

    from .app import create_app
    from .settings import ServiceSettings

    try:
        settings = ServiceSettings.from_env(model_path=choose_model(args.model, args.db),
                                            host=args.host, port=args.port,
                                            max_items=args.max_items)
    except ValidationError as err:
        raise ParameterError(describe_validation_error(ServiceSettings, err)) from None
    from .surrogate import Surrogate

    Surrogate(settings.model_path)  # refuse a bad model before binding the port
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port,
                log_level="warning", access_log=False)
    return {}
