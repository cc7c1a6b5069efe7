"""What the service answers outside the model's validity region (issues 6 and 14): the
``outside`` policies end to end (reject names the items, clamp answers at the projected
point, extrapolate at the point itself unless that leaves the physical range), and only
symmetric positive definite tensors from every policy, in process and on the wire.
"""
import httpx
import numpy as np
import pytest

from grainheat.clients.api.client import ConductivityClient
from grainheat.services.contracts.card import ValidityRegion
from grainheat.services.inference.registry import default_model_path
from grainheat.services.inference.surrogate import (
    MODES,
    NonPhysicalError,
    OutsideValidityError,
    Surrogate,
)

from .helpers import fabric_rows, post_binary, rotate_principal

REL = 1e-12


@pytest.fixture(scope="module")
def surrogate():
    return Surrogate(default_model_path())


@pytest.fixture(scope="module")
def region(server):
    """The validity region as the running server reports it (its model card)."""
    return ValidityRegion.from_card(httpx.get(server + "/v1/model").json())


# 1. the outside policies ---------------------------------------------------------------------

OUT_ETA = [0.13, 0.40, 0.15, 0.13]  # items 1 (η far too high) and 3 (f far too high) outside
OUT_F = [0.01, 0.0, -0.02, 0.5]
OUT_K = [100.0, 50.0, 100.0, 200.0]


def test_reject_is_a_422_that_names_the_items(server):
    body = {"porosity": OUT_ETA, "fabric": OUT_F, "conductivity": OUT_K, "outside": "reject"}
    r = httpx.post(server + "/v1/conductivity", json=body, timeout=10)
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert "reject" in detail and "2 items outside" in detail and "[1, 3]" in detail
    r = post_binary(server, {"porosity": np.array(OUT_ETA), "fabric": np.array(OUT_F)},
                     np.array(OUT_K), outside="reject")
    assert r.status_code == 422 and "[1, 3]" in r.json()["detail"]
    # all inside: reject answers normally
    ok = httpx.post(server + "/v1/conductivity", timeout=10, json={
        **body, "porosity": [OUT_ETA[0], OUT_ETA[2]], "fabric": [OUT_F[0], OUT_F[2]],
        "conductivity": 100.0})
    assert ok.status_code == 200 and ok.json()["inside"] == [True, True]


def test_clamp_answers_at_the_projected_point(server, region):
    with ConductivityClient(server) as client:
        clamp = client.conductivity(OUT_ETA, OUT_F, OUT_K, "clamp")
        projected = region.project(np.column_stack([OUT_ETA, OUT_F]))
        assert region.contains(projected).all()
        assert not np.allclose(projected, np.column_stack([OUT_ETA, OUT_F]))
        at_edge = client.conductivity(projected[:, 0], projected[:, 1], OUT_K, "extrapolate")
    assert clamp.inside.tolist() == [True, False, True, False]
    assert at_edge.inside.all()
    assert clamp.conductivity == pytest.approx(at_edge.conductivity, rel=REL, abs=1e-300)


def test_clamp_with_a_rotated_full_fabric(server, region):
    """An outside fabric tensor is clamped in its principal frame and rotated back."""
    theta, f_out, eta = 0.6, 0.4, 0.13
    fab = fabric_rows([f_out], [theta])
    with ConductivityClient(server) as client:
        clamp = client.conductivity([eta], fab, 90.0, "clamp")
        edge = region.project(np.array([[eta, f_out]]))[0]
        principal = client.conductivity([edge[0]], [edge[1]], 90.0).conductivity
    assert clamp.inside.tolist() == [False]
    expected = rotate_principal(principal[:, :2], [theta])
    assert clamp.conductivity == pytest.approx(expected, rel=1e-10, abs=1e-12 * expected.max())


NEAR_ETA = [0.13, 0.19, 0.15, 0.13]  # items 1 and 3 just outside, where the network is > 0
NEAR_F = [0.01, 0.0, -0.02, 0.11]


def test_extrapolate_flags_and_answers_at_the_point_itself(server, surrogate):
    with ConductivityClient(server) as client:
        default = client.conductivity(NEAR_ETA, NEAR_F, OUT_K)  # the default policy: clamp
        ext = client.conductivity(NEAR_ETA, NEAR_F, OUT_K, "extrapolate")
        clamp = client.conductivity(NEAR_ETA, NEAR_F, OUT_K, "clamp")
    assert ext.inside.tolist() == default.inside.tolist() == [True, False, True, False]
    assert np.array_equal(default.conductivity, clamp.conductivity)
    network = np.array(OUT_K)[:, None] * surrogate.dimensionless(np.array(NEAR_ETA),
                                                                 np.array(NEAR_F))
    assert ext.conductivity[:, :2] == pytest.approx(network, rel=REL)
    assert np.all(np.isfinite(ext.conductivity)) and np.all(ext.conductivity[:, 2] == 0)
    inside = ext.inside
    assert ext.conductivity[inside] == pytest.approx(clamp.conductivity[inside], rel=REL)
    for i in np.nonzero(~inside)[0]:  # outside: not the clamped answer
        assert abs(ext.conductivity[i, 0] - clamp.conductivity[i, 0]) > 1e-6 * OUT_K[i]


def test_extrapolate_into_negative_conductivity_is_a_422(server):
    """η = 0.40 is far outside: the network answers K̃ < 0 there, which is refused."""
    body = {"porosity": OUT_ETA, "fabric": OUT_F, "conductivity": OUT_K,
            "outside": "extrapolate"}
    r = httpx.post(server + "/v1/conductivity", json=body, timeout=10)
    assert r.status_code == 422 and "physical range" in r.json()["detail"]
    assert "[1" in r.json()["detail"]


# 2. physical answers only --------------------------------------------------------------------

def _spd(k: np.ndarray) -> bool:
    kxx, kyy, kxy = k[:, 0], k[:, 1], k[:, 2]
    return bool(np.all(kxx > 0) and np.all(kxx * kyy - kxy * kxy > 0))


@pytest.fixture(scope="module")
def far_grid():
    eta, f = np.meshgrid(np.linspace(0.01, 0.9, 24), np.linspace(-1.0, 1.0, 21))
    return eta.ravel(), f.ravel()


@pytest.mark.parametrize("mode", MODES)
def test_every_policy_answers_spd_or_refuses_far_outside(far_grid, mode):
    """Item by item over η ∈ [0.01, 0.9], f ∈ [−1, 1], scalar and rotated full fabric: an
    answer is symmetric positive definite, else the call is refused (OutsideValidity or
    NonPhysical, a 422 on the wire)."""
    surrogate = Surrogate(default_model_path())
    eta, f = far_grid
    theta = 0.7
    c, s = np.cos(theta), np.sin(theta)
    tensor = np.column_stack([0.5 + 0.5 * f * (c * c - s * s), 0.5 - 0.5 * f * (c * c - s * s),
                              f * c * s])
    answered = 0
    for i in range(eta.size):
        for fabric in (f[i:i + 1], tensor[i:i + 1]):
            try:
                k, _ = surrogate.conductivity(eta[i:i + 1], fabric, 100.0, mode)
            except (OutsideValidityError, NonPhysicalError):
                continue
            assert _spd(k), (eta[i], f[i], k)
            answered += 1
    if mode == "clamp":
        assert answered == 2 * eta.size  # clamp always answers
    else:
        assert 0 < answered < 2 * eta.size  # the inside items, and only some outside


def test_the_server_clamps_the_far_grid_to_spd(server, far_grid):
    eta, f = far_grid
    r = httpx.post(server + "/v1/conductivity", json={"porosity": eta.tolist(),
                                                      "fabric": f.tolist(),
                                                      "conductivity": 100.0})
    k = np.column_stack([r.json()[c] for c in ("kxx", "kyy", "kxy")])
    assert r.status_code == 200 and _spd(k) and not all(r.json()["inside"])
    r = httpx.post(server + "/v1/conductivity", json={"porosity": eta.tolist(),
                                                      "fabric": f.tolist(),
                                                      "conductivity": 100.0,
                                                      "outside": "extrapolate"})
    assert r.status_code == 422 and "physical range" in r.json()["detail"]

