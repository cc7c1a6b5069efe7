"""Typed service settings, checked at start-up: from keyword values (the ``serve`` flags)
first, then the environment (``GRAINHEAT_<FIELD>``, e.g. ``GRAINHEAT_API_TOKEN``), then the
defaults (pydantic-settings)."""
from __future__ import annotations

import ipaddress
import re
from pathlib import Path

from pydantic import AliasChoices, Field, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from .flags import TUNABLE as T


class ServiceSettings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="GRAINHEAT_", frozen=True, extra="forbid")

    model_path: Path = Field(description="the .onnx file; its card must sit beside it")
    host: str = Field(T["host"][1], description=T["host"][2])
    port: int = Field(T["port"][1], ge=0, le=65535, description=T["port"][2])
    db_path: Path | None = Field(None, description="the registry a reload by sha256 looks "
                                                   "models up in (default: the shipped database)")
    # the environment names of the tokens are GRAINHEAT_API_TOKEN and GRAINHEAT_ADMIN_TOKEN
    # only (an alias without the prefix would also read a variable named plainly TOKEN);
    # repr=False: a settings object printed or logged shows no secret
    token: str | None = Field(None, description="API token (GRAINHEAT_API_TOKEN)", repr=False,
                              validation_alias=AliasChoices("GRAINHEAT_API_TOKEN"))
    admin_token: str | None = Field(None, description="token of the admin routes "
                                                      "(GRAINHEAT_ADMIN_TOKEN)", repr=False)
    max_items: int = Field(T["max_items"][1], ge=1, description=T["max_items"][2])
    max_body_bytes: int = Field(T["max_body_bytes"][1], ge=1024,
                                description=T["max_body_bytes"][2])
    body_timeout: float = Field(T["body_timeout"][1], gt=0, description=T["body_timeout"][2])
    header_timeout: float = Field(T["header_timeout"][1], gt=0,
                                  description=T["header_timeout"][2])
    max_header_bytes: int = Field(T["max_header_bytes"][1], ge=1024, le=16 * 1024 * 1024,
                                  description=T["max_header_bytes"][2])
    keep_alive_timeout: int = Field(T["keep_alive_timeout"][1], ge=1,
                                    description=T["keep_alive_timeout"][2])
    limit_concurrency: int = Field(T["limit_concurrency"][1], ge=1,
                                   description=T["limit_concurrency"][2])
    limit_connections: int = Field(T["limit_connections"][1], ge=2,
                                   description=T["limit_connections"][2])
    graceful_timeout: int = Field(T["graceful_timeout"][1], ge=0,
                                  description=T["graceful_timeout"][2])
    parse_processes: int = Field(T["parse_processes"][1], ge=1, le=64,
                                 description=T["parse_processes"][2])
    access_log: bool = Field(T["access_log"][1], description=T["access_log"][2])

    @model_validator(mode="after")
    def _token_off_loopback(self):
        if not _is_loopback(self.host) and not self.token:
            raise ValueError(f"binding {self.host} (not loopback) requires an API token: set "
                             "GRAINHEAT_API_TOKEN")
        return self

    @model_validator(mode="after")
    def _admin_token_apart(self):
        if self.admin_token and self.admin_token == self.token:  # the message shows neither
            raise ValueError("GRAINHEAT_ADMIN_TOKEN must differ from GRAINHEAT_API_TOKEN")
        return self

    @model_validator(mode="after")
    def _connections_above_concurrency(self):
        if self.limit_connections <= self.limit_concurrency:
            raise ValueError(f"--limit-connections ({self.limit_connections}) must exceed "
                             f"--limit-concurrency ({self.limit_concurrency}): a new "
                             "connection closes one that is not being worked on, so there "
                             "must be one")
        return self

    @field_validator("token", "admin_token", mode="before")
    @classmethod
    def _empty_token_is_none(cls, value):
        return value or None

    @field_validator("token", "admin_token", mode="after")
    @classmethod
    def _token_charset(cls, value):
        """RFC 6750's b64token: what an ``Authorization: Bearer`` header can carry as is. A
        space at either end would be stripped from the header (never matching), and
        non-ASCII is read differently by HTTP stacks; the message does not show the token."""
        if value is not None and not TOKEN.fullmatch(value):
            raise ValueError("a token must be letters, digits and - . _ ~ + / (then = "
                             "padding), with no space or other character; this one is not "
                             f"({len(value)} characters, not shown)")
        return value

    @classmethod
    def from_env(cls, **values) -> ServiceSettings:
        """The given values, and the environment for the others."""
        return cls(**values)


TOKEN = re.compile(r"[A-Za-z0-9\-._~+/]+=*")
SECRET_FIELDS = ("token", "admin_token")


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False
