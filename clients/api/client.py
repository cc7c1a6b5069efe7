"""Typed client of the inference API (httpx, sync and async).

Numpy arrays in and out; keep-alive; retries with exponential backoff on connection errors
and 503; the binary body chosen by itself for batches of ``binary_from`` items or more. A
model whose inputs derive from the stress needs ``stress=`` (σxx, σyy, σxy) [n, 3] in Pa,
one of the coordination ``coordination=`` z [n] (contacts per disk, ≥ 0); a model with an
uncertainty output answers σ of K too (:attr:`Answer.k_sd`).
"""
from __future__ import annotations

from dataclasses import dataclass

import httpx
import numpy as np
from tenacity import (
    AsyncRetrying,
    Retrying,
    retry_if_exception_type,
    retry_if_result,
    stop_after_attempt,
    wait_exponential,
)

from grainheat.services.contracts.wire import (
    BINARY,
    COORDINATION,
    DEFAULT_MODE,
    STRESS,
    decode_binary,
    decode_binary_sd,
)

RETRYABLE = (httpx.ConnectError, httpx.ReadError, httpx.RemoteProtocolError,
             httpx.ConnectTimeout)


CONNECT_RETRIES = 2  # a refused connection: tried 3 times in ~0.3 s, then ServiceUnreachable


class ServiceUnreachable(ConnectionError):
    """No service answers at the URL (refused, no route, no such host): a dead or never
    started server, named with its URL, after a brief retry only."""

    def __init__(self, url: str, reason: str):
        super().__init__(f"no grainheat service at {url} ({reason}); start one with "
                         "`grainheat serve` or give the right URL (GRAINHEAT_URL)")
        self.url = url


def _stop(retries: int, wait_for_start: float):
    """Stop after ``retries`` + 1 tries; when the connection itself is refused, after
    CONNECT_RETRIES + 1 tries and once ``wait_for_start`` seconds have passed: a dead server
    does not come back in the seconds a retry waits, so by default a refused connection fails
    fast, and a caller that has just started a server says how long to wait for it; a
    connection lost mid-request or a 503 (the model being swapped) is worth the longer retry."""
    longest = stop_after_attempt(retries + 1)
    refused = stop_after_attempt(min(retries, CONNECT_RETRIES) + 1)

    def stop(state) -> bool:
        failed = state.outcome is not None and state.outcome.failed
        if failed and isinstance(state.outcome.exception(), httpx.ConnectError):
            return refused(state) and state.seconds_since_start >= wait_for_start
        return longest(state)

    return stop


def _retry_policy(retries: int, backoff: float, wait_for_start: float = 0.0) -> dict:
    """Retry connection failures and 503s (the service is starting or swapping its model),
    waiting backoff · 2^k s (at most 2 s) before try k + 1; a refused connection only briefly,
    or for ``wait_for_start`` s (:func:`_stop`); after the last try, the last response is
    returned or the last error raised (tenacity)."""
    return {"stop": _stop(retries, wait_for_start),
            "wait": wait_exponential(multiplier=backoff, max=2.0),
            "retry": (retry_if_exception_type(RETRYABLE)
                      | retry_if_result(lambda response: response.status_code == 503)),
            "retry_error_callback": lambda state: state.outcome.result()}


def _reason(err: Exception) -> str:
    text = str(err).strip()
    return text.split("] ")[-1] if text else type(err).__name__


class ApiError(RuntimeError):
    """The service answered with an error; ``status`` and the service's message."""

    def __init__(self, status: int, message: str):
        super().__init__(f"HTTP {status}: {message}")
        self.status = status


@dataclass(frozen=True)
class Answer:
    conductivity: np.ndarray  # [n, 3] (Kxx, Kyy, Kxy), W/(m·K)
    inside: np.ndarray  # [n] bool
    model_sha256: str
    k_sd: np.ndarray | None = None  # [n, 3] σ of (Kxx, Kyy, Kxy), W/(m·K), if the model says


def _request(porosity, fabric, k, outside, binary_from, stress=None, coordination=None):
    eta = np.ascontiguousarray(porosity, dtype="<f8").ravel()
    fab = np.asarray(fabric, dtype="<f8")
    kk = np.asarray(k, dtype="<f8")
    n = eta.size
    sig = None if stress is None else np.asarray(stress, dtype="<f8").reshape(-1, 3)
    z = None if coordination is None else np.asarray(coordination, dtype="<f8").ravel()
    if n >= binary_from:
        cols = ["porosity", "fabric"] if fab.ndim == 1 else ["porosity", "fabric_xx",
                                                             "fabric_yy", "fabric_xy"]
        parts = [eta] + ([fab] if fab.ndim == 1 else [fab[:, 0], fab[:, 1], fab[:, 2]])
        if sig is not None:
            if sig.shape[0] != n:  # the binary body could not say which rows are missing
                raise ValueError(f"stress: {sig.shape[0]} rows for {n} items")
            cols += list(STRESS)
            parts += [sig[:, 0], sig[:, 1], sig[:, 2]]
        if z is not None:
            if z.size != n:
                raise ValueError(f"coordination: {z.size} values for {n} items")
            cols.append(COORDINATION)
            parts.append(z)
        parts.append(kk.ravel() if kk.ndim else kk.reshape(1))
        body = b"".join(np.ascontiguousarray(p, dtype="<f8").tobytes() for p in parts)
        headers = {"content-type": BINARY, "x-grainheat-items": str(n),
                   "x-grainheat-columns": ",".join(cols + ["conductivity"]),
                   "x-grainheat-outside": outside}
        return {"content": body, "headers": headers}, n
    payload = {"porosity": eta.tolist(), "outside": outside,
               "conductivity": kk.tolist() if kk.ndim else float(kk)}
    if fab.ndim == 1:
        payload["fabric"] = fab.tolist()
    else:
        payload.update(fabric_xx=fab[:, 0].tolist(), fabric_yy=fab[:, 1].tolist(),
                       fabric_xy=fab[:, 2].tolist())
    if sig is not None:
        payload.update(stress_xx=sig[:, 0].tolist(), stress_yy=sig[:, 1].tolist(),
                       stress_xy=sig[:, 2].tolist())
    if z is not None:
        payload[COORDINATION] = z.tolist()
    return {"json": payload}, n


def _answer(response: httpx.Response, n: int) -> Answer:
    if response.status_code != 200:
        try:
            message = response.json().get("detail", response.text)
        except ValueError:
            message = response.text
        raise ApiError(response.status_code, str(message))
    if response.headers.get("content-type", "").startswith(BINARY):
        tensor, inside = decode_binary(response.content, n)
        sd = (decode_binary_sd(response.content, n)
              if "kxx_sd" in response.headers.get("x-grainheat-columns", "") else None)
        return Answer(tensor, inside, response.headers.get("x-grainheat-model", ""), sd)
    data = response.json()
    sd = data.get("k_sd")
    return Answer(np.column_stack([data["kxx"], data["kyy"], data["kxy"]]),
                  np.asarray(data["inside"], dtype=bool), data["model_sha256"],
                  None if sd is None else np.asarray(sd, dtype=float).reshape(-1, 3))


class ConductivityClient:
    """Synchronous client. ``token``: the service's API token, if it has one."""

    def __init__(self, base_url: str, token: str | None = None, timeout: float = 30.0,
                 retries: int = 4, backoff: float = 0.1, binary_from: int = 1000,
                 wait_for_start: float = 0.0):
        headers = {"authorization": f"Bearer {token}"} if token else {}
        self.http = httpx.Client(base_url=base_url, headers=headers, timeout=timeout)
        self.retries, self.backoff, self.binary_from = retries, backoff, binary_from
        self.wait_for_start = wait_for_start  # s a refused connection is retried for

    def close(self) -> None:
        self.http.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _send(self, method: str, url: str, **kwargs) -> httpx.Response:
        retrying = Retrying(**_retry_policy(self.retries, self.backoff, self.wait_for_start))
        try:
            return retrying(self.http.request, method, url, **kwargs)
        except httpx.ConnectError as err:
            raise ServiceUnreachable(str(self.http.base_url), _reason(err)) from None

    def conductivity(self, porosity, fabric, k, outside: str = DEFAULT_MODE,
                     stress=None, coordination=None) -> Answer:
        """K for each item: ``fabric`` is f [n] or (Fxx, Fyy, Fxy) [n, 3]; k scalar or [n];
        ``stress`` (σxx, σyy, σxy) [n, 3], Pa, compression positive, in the fabric's axes
        (needed by a model of the stress), ``coordination`` z [n], contacts per disk, ≥ 0
        (needed by a model of it); GET /readyz's ``request_fields`` say which."""
        kwargs, n = _request(porosity, fabric, k, outside, self.binary_from, stress,
                             coordination)
        return _answer(self._send("POST", "/v1/conductivity", **kwargs), n)

    def model(self) -> dict:
        response = self._send("GET", "/v1/model")
        if response.status_code != 200:
            raise ApiError(response.status_code, response.text)
        return response.json()

    def readiness(self) -> dict:
        """``GET /readyz``'s body: the served model's sha256, ``inputs``, ``request_fields``
        and ``k_sd`` (raises :class:`ApiError` unless ready)."""
        response = self._send("GET", "/readyz")
        if response.status_code != 200:
            raise ApiError(response.status_code, response.text)
        return response.json()

    def ready(self) -> bool:
        try:
            return self._send("GET", "/readyz").status_code == 200
        except RETRYABLE:
            return False


class AsyncConductivityClient:
    """The same, with ``httpx.AsyncClient``."""

    def __init__(self, base_url: str, token: str | None = None, timeout: float = 30.0,
                 retries: int = 4, backoff: float = 0.1, binary_from: int = 1000,
                 wait_for_start: float = 0.0):
        headers = {"authorization": f"Bearer {token}"} if token else {}
        self.http = httpx.AsyncClient(base_url=base_url, headers=headers, timeout=timeout)
        self.retries, self.backoff, self.binary_from = retries, backoff, binary_from
        self.wait_for_start = wait_for_start  # s a refused connection is retried for

    async def aclose(self) -> None:
        await self.http.aclose()

    async def __aenter__(self):
        return self

    async def __aexit__(self, *exc):
        await self.aclose()

    async def _send(self, method: str, url: str, **kwargs) -> httpx.Response:
        retrying = AsyncRetrying(**_retry_policy(self.retries, self.backoff, self.wait_for_start))
        try:
            return await retrying(self.http.request, method, url, **kwargs)
        except httpx.ConnectError as err:
            raise ServiceUnreachable(str(self.http.base_url), _reason(err)) from None

    async def conductivity(self, porosity, fabric, k, outside: str = DEFAULT_MODE,
                           stress=None, coordination=None) -> Answer:
        kwargs, n = _request(porosity, fabric, k, outside, self.binary_from, stress,
                             coordination)
        return _answer(await self._send("POST", "/v1/conductivity", **kwargs), n)
