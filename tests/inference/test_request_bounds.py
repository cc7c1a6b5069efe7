"""Body-size and item bounds exactly at their limits, for every request shape (issue 27): a
server with --max-items 4 and --max-body-bytes 2048 serving the state model (stress and
coordination inputs). Each shape — f or the full fabric, one k or k per item, stress rows or
the three stress columns, JSON or binary — is answered at exactly 4 items and refused (413)
at 5; a body of exactly 2048 bytes (padded with JSON whitespace) is answered and one byte
more refused, sent with a Content-Length and sent chunked without one."""
import json

import httpx
import numpy as np
import pytest

from grainheat.services.inference.registry import default_model_path

from .conftest import running_server
from .helpers import post_binary

MAX_ITEMS, MAX_BODY = 4, 2048
STATE_MODEL = default_model_path().parent / "surrogate_state.onnx"


@pytest.fixture(scope="module")
def url():
    with running_server("--max-items", str(MAX_ITEMS), "--max-body-bytes", str(MAX_BODY),
                        model=STATE_MODEL) as u:
        yield u


def _body(n: int, shape: str) -> dict:
    body: dict = {"porosity": [0.13] * n, "coordination": [4.0] * n}
    if shape.startswith("full"):
        body.update(fabric_xx=[0.55] * n, fabric_yy=[0.45] * n, fabric_xy=[0.0] * n)
    else:
        body["fabric"] = [0.1] * n
    body["conductivity"] = [100.0] * n if "per-item-k" in shape else 100.0
    if "stress-columns" in shape:
        body.update(stress_xx=[2.0e5] * n, stress_yy=[1.5e5] * n, stress_xy=[0.0] * n)
    else:
        body["stress"] = [[2.0e5, 1.5e5, 0.0]] * n
    return body


SHAPES = ["f", "full", "f-per-item-k", "full-per-item-k", "full-per-item-k-stress-columns"]


def _post(url, content, **kw):
    return httpx.post(url + "/v1/conductivity", content=content, timeout=30,
                      headers={"content-type": "application/json"}, **kw)


@pytest.mark.parametrize("shape", SHAPES)
def test_json_items_at_the_limit_are_answered_and_one_more_refused(url, shape):
    at = _post(url, json.dumps(_body(MAX_ITEMS, shape)).encode())
    assert at.status_code == 200, at.text
    assert len(at.json()["kxx"]) == len(at.json()["inside"]) == MAX_ITEMS
    over = _post(url, json.dumps(_body(MAX_ITEMS + 1, shape)).encode())
    assert over.status_code == 413, over.text


@pytest.mark.parametrize("full", [False, True])
def test_binary_items_at_the_limit_are_answered_and_one_more_refused(url, full):
    def columns(n):
        c = {"porosity": np.full(n, 0.13)}
        if full:
            c.update(fabric_xx=np.full(n, 0.55), fabric_yy=np.full(n, 0.45),
                     fabric_xy=np.zeros(n))
        else:
            c["fabric"] = np.full(n, 0.1)
        c.update(stress_xx=np.full(n, 2.0e5), stress_yy=np.full(n, 1.5e5),
                 stress_xy=np.zeros(n), coordination=np.full(n, 4.0))
        return c

    at = post_binary(url, columns(MAX_ITEMS), np.full(MAX_ITEMS, 100.0))
    assert at.status_code == 200, at.text
    over = post_binary(url, columns(MAX_ITEMS + 1), np.full(MAX_ITEMS + 1, 100.0))
    assert over.status_code == 413, over.text


def _padded(size: int) -> bytes:
    raw = json.dumps(_body(MAX_ITEMS, "full-per-item-k")).encode()
    assert len(raw) < size
    return raw[:-1] + b" " * (size - len(raw)) + b"}"


@pytest.mark.parametrize("chunked", [False, True])
def test_a_body_of_exactly_the_byte_limit_is_answered_and_one_byte_more_refused(url, chunked):
    for size, status in ((MAX_BODY, 200), (MAX_BODY + 1, 413)):
        body = _padded(size)
        assert len(body) == size
        content = (iter([body[:1000], body[1000:]]) if chunked else body)
        r = _post(url, content)
        assert r.status_code == status, (size, r.text)
