"""Requests and tensors shared by the service's tests: a good JSON body, a hand-built binary
request, and fabric and conductivity tensors rotated by hand."""
import math

import httpx
import numpy as np

from grainheat.services.contracts.wire import BINARY

GOOD = b'{"porosity": [0.13], "fabric": [0.0], "conductivity": 100}'


def rotation(theta: float) -> np.ndarray:
    return np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])


def fabric_rows(f0, theta) -> np.ndarray:
    """(Fxx, Fyy, Fxy) rows of F = R(θ) diag((1+f0)/2, (1−f0)/2) R(θ)ᵀ."""
    rows = []
    for f, t in zip(np.broadcast_to(f0, np.shape(theta)), theta):
        r = rotation(t)
        tensor = r @ np.diag([(1 + f) / 2, (1 - f) / 2]) @ r.T
        rows.append([tensor[0, 0], tensor[1, 1], tensor[0, 1]])
    return np.array(rows)


def rotate_principal(k12: np.ndarray, theta) -> np.ndarray:
    """(Kxx, Kyy, Kxy) rows of R(θ) diag(k1, k2) R(θ)ᵀ, by hand."""
    rows = []
    for (k1, k2), t in zip(k12, theta):
        r = rotation(t)
        k = r @ np.diag([k1, k2]) @ r.T
        rows.append([k[0, 0], k[1, 1], k[0, 1]])
    return np.array(rows)


def post_binary(url: str, columns: dict, k, outside: str | None = None) -> httpx.Response:
    """A hand-built binary request (schemas.py layout): the columns in order, then k."""
    n = len(next(iter(columns.values())))
    kk = np.atleast_1d(np.asarray(k, dtype="<f8"))
    body = b"".join(np.ascontiguousarray(c, dtype="<f8").tobytes() for c in columns.values())
    body += kk.tobytes()
    headers = {"content-type": BINARY, "x-grainheat-items": str(n),
               "x-grainheat-columns": ",".join([*columns, "conductivity"])}
    if outside:
        headers["x-grainheat-outside"] = outside
    return httpx.post(url + "/v1/conductivity", content=body, headers=headers, timeout=30)
