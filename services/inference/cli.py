"""``grainheat serve``: start the inference service (uvicorn).

Every setting of :class:`.settings.ServiceSettings` is a flag here and an environment
variable (``GRAINHEAT_<NAME>``); a flag wins over the environment, which wins over the
default. The tokens come from the environment only (a flag would show in ``ps``).
"""
from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

from pydantic import ValidationError

from grainheat.services.cli_common import add_json_flag
from grainheat.services.contracts.errors import ParameterError
from grainheat.services.hangups import hold_hangups

from .flags import TUNABLE  # plain data: no pydantic-settings at registration

log = logging.getLogger(__name__)

DESCRIPTION = """\
Start the inference service (uvicorn) and serve until stopped (Ctrl-C or SIGTERM; SIGHUP
reloads the model). The URL it listens on is logged on stderr once it is up.

Every setting below is a flag here and an environment variable (GRAINHEAT_<NAME>); a flag
wins over the environment, which wins over the default. The tokens come from the
environment only (a flag would show in ps): GRAINHEAT_API_TOKEN, GRAINHEAT_ADMIN_TOKEN;
any host but loopback needs GRAINHEAT_API_TOKEN."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="the inference service (FastAPI + onnxruntime)",
                       description=DESCRIPTION)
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
    add_json_flag(p, "at exit, print one JSON object on stdout (the URL it served on, the "
                     "model, its sha256, the seconds served) and nothing else")


def cmd_serve(args: argparse.Namespace) -> dict:
    # Imported when the command runs: registering it (``grainheat --help``) must not load the
    # web stack, pydantic-settings, onnxruntime, numba or h5py, and without the serve extra
    # the command says what is missing instead of failing at import.
    hangups = hold_hangups()  # from here a SIGHUP asks for a reload; it no longer kills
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
        raise ParameterError(describe_settings_error(err)) from None
    _open_files(settings.limit_connections)
    model = Surrogate(settings.model_path)  # refuse a bad model before binding the port
    if settings.access_log:
        handler = logging.StreamHandler()
        access = logging.getLogger("grainheat.access")
        access.addHandler(handler)
        access.setLevel(logging.INFO)
    protocol = guarded_protocol(settings.header_timeout, settings.body_timeout,
                                settings.max_header_bytes, settings.limit_concurrency,
                                settings.limit_connections)
    config = uvicorn.Config(create_app(settings, model, hangups), host=settings.host,
                            port=settings.port, http=protocol,
                            timeout_keep_alive=settings.keep_alive_timeout,
                            timeout_graceful_shutdown=settings.graceful_timeout,
                            log_level="warning", access_log=False)
    server = _server_class()(config)
    started = time.monotonic()
    try:
        server.run()
    except KeyboardInterrupt:  # a second Ctrl-C during shutdown
        pass
    except SystemExit as stop:  # uvicorn's way to say it could not start (1 or 3)
        if stop.code:
            raise _not_started(settings) from None
        raise
    if not server.started:
        raise _not_started(settings)
    return {"url": server.url, "model": str(settings.model_path), "sha256": model.card.get(
        "sha256"), "served_s": round(time.monotonic() - started, 3)}


def _not_started(settings) -> RuntimeError:
    return RuntimeError(f"the server could not start on {settings.host}:{settings.port} "
                        "(uvicorn's message is above: the port in use, or an address not of "
                        "this machine?)")


def _url(host: str, port: int) -> str:
    return f"http://[{host}]:{port}" if ":" in host else f"http://{host}:{port}"


def _server_class():
    """uvicorn's Server that logs the URL it listens on (the bound port, so ``--port 0``
    names the port the system chose) once the socket is open and the model loaded."""
    import uvicorn  # the serve extra: imported when the command runs

    class LoggedServer(uvicorn.Server):
        url: str | None = None

        async def startup(self, sockets=None) -> None:
            await super().startup(sockets)
            if self.started:
                host, port = self.servers[0].sockets[0].getsockname()[:2]
                self.url = _url(self.config.host or host, port)
                log.info("grainheat serve: listening on %s (docs at %s/docs; Ctrl-C stops)",
                         self.url, self.url)

    return LoggedServer


SECRET_FIELDS = ("token", "admin_token", "GRAINHEAT_API_TOKEN")
ENV_NAMES = {"token": "GRAINHEAT_API_TOKEN", "GRAINHEAT_API_TOKEN": "GRAINHEAT_API_TOKEN",
             "admin_token": "GRAINHEAT_ADMIN_TOKEN", "model_path": "--model", "db_path": "--db"}


def describe_settings_error(err: ValidationError) -> str:
    """One part per bad setting, named by its flag or environment variable; a token's value,
    and the values of a check across settings (which hold the tokens), are never shown."""
    parts = []
    for e in err.errors(include_url=False):
        top = str(e["loc"][0]) if e["loc"] else ""
        name = ENV_NAMES.get(top) or ("--" + top.replace("_", "-") if top else "settings")
        message = e["msg"].removeprefix("Value error, ")
        shown = "" if not top or top in SECRET_FIELDS else f" (got {e.get('input')!r})"
        parts.append(f"{name}: {message}{shown}")
    return "; ".join(parts)


def _open_files(connections: int) -> None:
    """Raise the soft open-file limit to what ``--limit-connections`` needs (with room for
    the model, the logs and the parser processes' pipes), or refuse the flag."""
    try:
        import resource  # noqa: PLC0415 (POSIX only)
    except ImportError:  # pragma: no cover - not POSIX: nothing to check
        return
    need = connections + 128
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft == resource.RLIM_INFINITY or soft >= need:
        return
    if hard != resource.RLIM_INFINITY and hard < need:
        raise ParameterError(f"--limit-connections: {connections} connections need {need} open "
                             f"files, above this process's hard limit of {hard} (ulimit -Hn); "
                             "lower the flag or raise the limit")
    resource.setrlimit(resource.RLIMIT_NOFILE, (need, hard))
