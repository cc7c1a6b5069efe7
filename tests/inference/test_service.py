"""The inference service on a real uvicorn server (127.0.0.1) and its client (issue 6)."""
import json
import math
import shutil
import threading
import time

import httpx
import numpy as np
import pytest

from grainheat.clients.api.client import ApiError, ConductivityClient
from grainheat.services.contracts.wire import BINARY
from grainheat.services.inference.registry import default_model_path
from grainheat.services.inference.surrogate import Surrogate

from .conftest import free_port, running_server
from .helpers import GOOD, post_binary


@pytest.fixture(scope="module")
def model():
    return Surrogate(default_model_path())


def test_answer_is_k_times_the_onnx_output(server, model):
    eta = np.array([0.11, 0.13, 0.17])
    f = np.array([0.01, -0.02, 0.04])
    with ConductivityClient(server) as client:
        answer = client.conductivity(eta, f, 100.0)
    expected = 100.0 * model.dimensionless(eta, f)
    assert answer.conductivity[:, :2] == pytest.approx(expected, rel=1e-12)
    assert np.all(answer.conductivity[:, 2] == 0) and answer.inside.all()
    assert answer.model_sha256 == model.sha256


def test_binary_equals_json(server):
    rng = np.random.default_rng(0)
    eta, f = rng.uniform(0.11, 0.17, 1500), rng.uniform(-0.02, 0.06, 1500)
    with ConductivityClient(server, binary_from=10**9) as as_json, \
            ConductivityClient(server, binary_from=1) as as_binary:
        a = as_json.conductivity(eta, f, rng.uniform(50, 150, 1500))
        b = as_binary.conductivity(eta, f, a.conductivity[:, 0] * 0 + 100.0)
        c = as_json.conductivity(eta, f, 100.0)
    assert b.conductivity == pytest.approx(c.conductivity, rel=1e-15)
    assert np.array_equal(b.inside, c.inside)


def test_outside_policies(server):
    """η = 0.19 lies just outside the region, where the network is still positive."""
    eta, f = [0.14, 0.19], [0.0, 0.0]
    with ConductivityClient(server) as client:
        default = client.conductivity(eta, f, 100.0)
        ext = client.conductivity(eta, f, 100.0, "extrapolate")
        clamp = client.conductivity(eta, f, 100.0, "clamp")
        with pytest.raises(ApiError) as err:
            client.conductivity(eta, f, 100.0, "reject")
    assert ext.inside.tolist() == [True, False] and clamp.inside.tolist() == [True, False]
    assert np.array_equal(default.conductivity, clamp.conductivity)  # clamp is the default
    assert ext.conductivity[0] == pytest.approx(clamp.conductivity[0])
    assert ext.conductivity[1, 0] != pytest.approx(clamp.conductivity[1, 0])
    assert err.value.status == 422 and "[1]" in str(err.value)


@pytest.mark.parametrize("theta", [0.3, math.pi / 2, -1.0])
def test_rotating_the_fabric_rotates_k(server, theta):
    f0 = 0.04
    rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    tensor = rot @ np.diag([(1 + f0) / 2, (1 - f0) / 2]) @ rot.T
    with ConductivityClient(server) as client:
        base = client.conductivity([0.13], [f0], 100.0).conductivity[0]
        turned = client.conductivity([0.13], [[tensor[0, 0], tensor[1, 1], tensor[0, 1]]],
                                     100.0).conductivity[0]
    k = rot @ np.array([[base[0], base[2]], [base[2], base[1]]]) @ rot.T
    assert turned == pytest.approx([k[0, 0], k[1, 1], k[0, 1]], abs=1e-9)


@pytest.mark.parametrize("body, status, expect", [
    ('{"porosity": [NaN], "fabric": [0], "conductivity": 100}', 422, "porosity.0: Input "
                                                                      "should be a finite"),
    ('{"porosity": [0.1], "fabric": [Infinity], "conductivity": 100}', 422, "fabric.0"),
    ('{"porosity": [1.2], "fabric": [0], "conductivity": 100}', 422, "(0, 1)"),
    ('{"porosity": [0.1], "fabric": [0], "conductivity": -1}', 422, "[1e-06, 10000]"),
    ('{"porosity": [0.1, 0.2], "fabric": [0], "conductivity": 100}', 422, "1 values"),
    ('{"porosity": [], "fabric": [], "conductivity": 100}', 422, "empty"),
    ('{"porosity": [0.1], "conductivity": 100}', 422, "either fabric"),
    ('{"porosity": [0.1], "fabric": [0], "conductivity": 100, "x": 1}', 422, "x: Extra"),
    ('{"porosity": [0.1], "fabric": [0], "conductivity": 100, "outside": "no"}', 422, "outside"),
    ('{"porosity": [0.1], "fabric": [0], "conductivity": 100', 400, "malformed JSON"),
    ('[1, 2]', 422, "JSON object"),
])
def test_bad_json_is_a_4xx_that_says_what(server, body, status, expect):
    r = httpx.post(server + "/v1/conductivity", content=body,
                   headers={"content-type": "application/json"})
    assert r.status_code == status and expect in r.json()["detail"]


def test_limits_content_type_and_binary_errors(server):
    big = {"porosity": [0.13] * 5001, "fabric": [0.0] * 5001, "conductivity": 100}
    r = httpx.post(server + "/v1/conductivity", json=big)
    assert r.status_code == 413 and "limit" in r.json()["detail"]
    r = httpx.post(server + "/v1/conductivity", content=b"x",
                   headers={"content-type": "text/plain"})
    assert r.status_code == 415
    headers = {"content-type": BINARY, "x-grainheat-items": "2",
               "x-grainheat-columns": "porosity,fabric,conductivity"}
    r = httpx.post(server + "/v1/conductivity", content=b"\0" * 17, headers=headers)
    assert r.status_code == 400 and "bytes" in r.json()["detail"]
    r = httpx.post(server + "/v1/conductivity", content=b"\0" * 40,
                   headers={**headers, "x-grainheat-columns": "porosity,k"})
    assert r.status_code == 400
    r = httpx.post(server + "/v1/conductivity", content=b"\0" * (70 * 1024 * 1024),
                   headers=headers)
    assert r.status_code == 413


def test_health_model_card_and_openapi(server, model):
    assert httpx.get(server + "/healthz").json() == {"status": "ok"}
    assert httpx.get(server + "/readyz").json()["model_sha256"] == model.sha256
    card = httpx.get(server + "/v1/model").json()
    assert card["sha256"] == model.sha256 and "validity" in card
    spec = httpx.get(server + "/openapi.json").json()
    content = spec["paths"]["/v1/conductivity"]["post"]["requestBody"]["content"]
    assert set(content) == {"application/json", BINARY}


def test_token_is_enforced_when_set():
    with running_server(env={"GRAINHEAT_API_TOKEN": "s3cret"}) as url:
        body = {"porosity": [0.13], "fabric": [0.0], "conductivity": 100}
        assert httpx.post(url + "/v1/conductivity", json=body).status_code == 401
        assert httpx.get(url + "/v1/model").status_code == 401
        assert httpx.get(url + "/healthz").status_code == 200
        with ConductivityClient(url, token="s3cret") as client:
            assert client.conductivity([0.13], [0.0], 100.0).conductivity.shape == (1, 3)


def test_binding_off_loopback_without_token_is_refused():
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "grainheat.clients.cli", "serve", "--host",
                          "0.0.0.0", "--port", str(free_port())], capture_output=True, text=True,
                         timeout=60, env={k: v for k, v in __import__("os").environ.items()
                                          if k != "GRAINHEAT_API_TOKEN"})
    assert out.returncode == 2 and "GRAINHEAT_API_TOKEN" in out.stderr


def _second_model(tmp_path):
    """A different valid model: the shipped one retrained for a few epochs."""
    pytest.importorskip("torch")
    from grainheat.db.store import Store, default_db_path
    from grainheat.services.training.job import run_training

    db = tmp_path / "grainheat.sqlite"  # a copy, so the shipped models table is left alone;
    shutil.copy(default_db_path(), db)  # rows name their arrays relative to the database
    shutil.copytree(default_db_path().with_suffix(".arrays"), db.with_suffix(".arrays"))
    with Store(db) as store:
        run_training(store, tmp_path / "m2", seed=3, epochs=50)
    return tmp_path / "m2" / "surrogate.onnx"


def test_model_swap_under_load_never_mixes_or_fails(tmp_path, model):
    second = _second_model(tmp_path)
    other = Surrogate(second)
    assert other.sha256 != model.sha256
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    shutil.copy(default_model_path(), shipped / "surrogate.onnx")
    shutil.copy(default_model_path().with_name("surrogate.card.json"),
                shipped / "surrogate.card.json")
    eta, f = np.array([0.12, 0.15]), np.array([0.01, 0.03])
    expected = {model.sha256: 100 * model.dimensionless(eta, f),
                other.sha256: 100 * other.dimensionless(eta, f)}
    registry = tmp_path / "grainheat.sqlite"  # _second_model registered the second model there
    swaps = 12  # alternately the registered second model and the configured file
    with running_server("--db", str(registry), model=shipped / "surrogate.onnx") as url:
        errors, seen, after_swap = [], [], []
        done = threading.Event()

        def load():
            with ConductivityClient(url) as client:
                for _ in range(4000):  # bounded: stops when the swaps are done
                    if done.is_set():
                        return
                    try:
                        a = client.conductivity(eta, f, 100.0)
                        ok = np.allclose(a.conductivity[:, :2], expected[a.model_sha256],
                                         rtol=1e-12)
                        seen.append(a.model_sha256 if ok else "mixed")
                    except Exception as err:  # noqa: BLE001
                        errors.append(repr(err))

        threads = [threading.Thread(target=load) for _ in range(4)]
        for t in threads:
            t.start()
        with ConductivityClient(url) as client:
            for k in range(swaps):
                target = other.sha256 if k % 2 == 0 else model.sha256
                body = {"sha256": other.sha256} if k % 2 == 0 else {}
                assert httpx.post(url + "/v1/admin/reload", json=body).status_code == 200
                # the swap is complete when its 200 arrives: the next answer is the new model's
                after_swap.append(client.conductivity(eta, f, 100.0).model_sha256 == target)
        done.set()
        for t in threads:
            t.join()
        assert after_swap == [True] * swaps  # every swap seen by a client that asked after it
        serving = httpx.get(url + "/readyz").json()["model_sha256"]
        assert serving == model.sha256  # the last swap re-read the configured file
        second.write_bytes(b"garbage")  # the registered file corrupted: refused, old one stays
        r = httpx.post(url + "/v1/admin/reload", json={"sha256": other.sha256})
        assert r.status_code == 409
        assert httpx.get(url + "/readyz").json()["model_sha256"] == serving
    assert not errors and "mixed" not in seen
    assert set(seen) <= {model.sha256, other.sha256}


def test_client_retries_until_the_server_is_up():
    port = free_port()
    url = f"http://127.0.0.1:{port}"

    def start_later():
        time.sleep(1.0)
        import subprocess
        import sys

        procs.append(subprocess.Popen([sys.executable, "-m", "grainheat.clients.cli", "serve",
                                       "--port", str(port)], stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL))

    procs = []
    starter = threading.Thread(target=start_later)
    starter.start()
    try:
        # a server being started: the caller says how long to wait (by default a refused
        # connection fails fast: tests/inference/test_dead_server.py)
        with ConductivityClient(url, retries=8, backoff=0.1, wait_for_start=60.0) as client:
            answer = client.conductivity([0.13], [0.0], 100.0)
        assert answer.conductivity.shape == (1, 3)
    finally:
        starter.join()
        for p in procs:
            p.terminate()
            p.wait(timeout=10)
    json.dumps(answer.conductivity.tolist())


def test_fvm_http_provider_equals_in_process(server, tmp_path):
    """Provider equivalence: the same scene through the service and through onnxruntime
    in-process gives the same temperatures (the same float32 network)."""
    from pathlib import Path

    from grainheat.clients.fvm.scene import load_scene
    from grainheat.clients.fvm.simulation import run_scene

    scenes = Path(__file__).resolve().parents[2] / "clients" / "scenes"
    text = (scenes / "baseline_isotropic.toml").read_text().replace(
        'kind = "uniform"\nporosity = 0.13\nfabric = 0.0',
        'kind = "subregions"\nporosity = [[0.11, 0.13, 0.15, 0.17], [0.12, 0.14, 0.16, 0.18]]\n'
        'fabric = [[0.0, 0.02, -0.01, 0.03], [0.01, 0.0, 0.04, -0.02]]').replace(
        "end = 5000.0", "end = 500.0").replace("times = [500.0, 1000.0, 2000.0, 5000.0]",
                                               "times = [250.0, 500.0]")
    results = {}
    for provider in ("onnx", "http"):
        conductivity = f'provider = "{provider}"' + (f'\nurl = "{server}"' if provider == "http"
                                                     else "")
        scene_text = text.replace('provider = "field"\nkxx = 26.0\nkyy = 26.0\nkxy = 0.0',
                                  conductivity)
        path = tmp_path / f"{provider}.toml"
        path.write_text(scene_text)
        scene, base = load_scene(path)
        results[provider] = run_scene(scene, base)
    a, b = results["onnx"], results["http"]
    assert a["coupling"]["cells_sent"] == b["coupling"]["cells_sent"] == 1280
    for t in ("250", "500"):
        assert b["mean_temperature_k"][t] == pytest.approx(a["mean_temperature_k"][t], abs=1e-12)
        for probe in a["probes_k"]:
            assert b["probes_k"][probe][t] == pytest.approx(a["probes_k"][probe][t], abs=1e-12)


def test_schemathesis_finds_no_server_error(server, tmp_path):
    """Property-based requests from the OpenAPI spec (bounded): never a 5xx."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    cli = shutil.which("schemathesis") or str(Path(sys.executable).with_name("schemathesis"))
    if not Path(cli).exists():
        pytest.skip("schemathesis is not installed")
    out = subprocess.run([cli, "run", server + "/openapi.json", "--checks",
                          "not_a_server_error", "--max-examples", "30", "--seed", "1"],
                         capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert out.returncode == 0, out.stdout[-3000:]
    assert "passed" in out.stdout


# the probe's minor findings (issue 25, case 6) ------------------------------------------------

@pytest.mark.parametrize("k", [5e-324, 1e-300, 1e300])
def test_k_out_of_range_is_a_422_not_a_zero_tensor(server, k):
    """k = 5e-324 was answered K = 0 (k·K̃ underflows: not positive definite); k is now held
    to [1e-6, 1e4] W/(m·K), a scene's range, in JSON and binary."""
    r = httpx.post(server + "/v1/conductivity", json={"porosity": [0.13], "fabric": [0.0],
                                                      "conductivity": k})
    assert r.status_code == 422 and "conductivity: must be in [1e-06, 10000]" in r.json()[
        "detail"]
    r = post_binary(server, {"porosity": [0.13], "fabric": [0.0]}, k)
    assert r.status_code == 422 and "conductivity" in r.json()["detail"]
    r = httpx.post(server + "/v1/conductivity", json={"porosity": [0.13], "fabric": [0.0],
                                                      "conductivity": 1e-6})
    assert r.status_code == 200 and r.json()["kxx"][0] > 0


@pytest.mark.parametrize("fabric, expect", [
    ((-0.5, -0.5, 0.0), "must be 1"),  # negative definite, answered isotropic and inside
    ((5.0, -4.0, 0.0), "positive semidefinite"),  # trace 1, absurd
    ((0.9, 0.1, 0.4), "positive semidefinite"),  # trace 1, det < 0
    ((0.6, 0.6, 0.0), "must be 1"),  # not normalized
])
def test_a_fabric_that_is_no_fabric_is_a_422(server, fabric, expect):
    fxx, fyy, fxy = fabric
    r = httpx.post(server + "/v1/conductivity", json={
        "porosity": [0.13, 0.13], "fabric_xx": [0.5, fxx], "fabric_yy": [0.5, fyy],
        "fabric_xy": [0.0, fxy], "conductivity": 100.0})
    assert r.status_code == 422 and expect in r.json()["detail"]
    assert "items [1]" in r.json()["detail"]
    r = post_binary(server, {"porosity": [0.13], "fabric_xx": [fxx], "fabric_yy": [fyy],
                             "fabric_xy": [fxy]}, 100.0)
    assert r.status_code == 422 and expect in r.json()["detail"]


def test_a_scalar_fabric_beyond_one_is_a_422(server):
    r = httpx.post(server + "/v1/conductivity", json={"porosity": [0.13], "fabric": [1.5],
                                                      "conductivity": 100.0})
    assert r.status_code == 422 and "fabric: must be in [−1, 1]" in r.json()["detail"]


@pytest.mark.parametrize("kind", ["APPLICATION/JSON", "Application/Json; charset=utf-8"])
def test_media_types_are_case_insensitive(server, kind):
    r = httpx.post(server + "/v1/conductivity", content=GOOD, headers={"content-type": kind})
    assert r.status_code == 200 and r.json()["inside"] == [True]
    n = 2
    body = np.array([0.13, 0.14, 0.0, 0.01, 100.0]).astype("<f8").tobytes()
    r = httpx.post(server + "/v1/conductivity", content=body, headers={
        "content-type": BINARY.upper(), "x-grainheat-items": str(n),
        "x-grainheat-columns": "porosity,fabric,conductivity"})
    assert r.status_code == 200 and len(r.content) == 25 * n


def test_two_authorization_headers_are_a_400_on_every_route():
    """The hot route read the last of two Authorization headers and FastAPI the first, so
    one request could be authorized by one and refused by the other; now two are a 400."""
    env = {"GRAINHEAT_API_TOKEN": "query-token", "GRAINHEAT_ADMIN_TOKEN": "admin-token"}
    twice = [("authorization", "Bearer query-token"), ("authorization", "Bearer wrong")]
    with running_server(env=env) as url, httpx.Client(base_url=url, timeout=10) as client:
        for order in (twice, twice[::-1]):
            headers = httpx.Headers(order)
            r = client.post("/v1/conductivity", content=GOOD,
                            headers=httpx.Headers([*order,
                                                   ("content-type", "application/json")]))
            assert r.status_code == 400 and "more than one authorization" in r.json()["detail"]
            assert client.get("/v1/model", headers=headers).status_code == 400
            admin = httpx.Headers([("authorization", "Bearer admin-token")] * 2)
            assert client.post("/v1/admin/reload", headers=admin).status_code == 400
        assert client.get("/v1/model", headers={"authorization": "Bearer query-token"}
                          ).status_code == 200
