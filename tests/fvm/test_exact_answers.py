"""The FVM against answers it must reproduce exactly (to round-off): layered media, flux
sides, heat sources, a full tensor next to insulated sides; scene inputs from .npz files; the
online coupling's changed-cell test for every input."""
import numpy as np
import pytest

from grainheat.clients.fvm.coupling import FunctionProvider, Microstructure, OnlineCoupling
from grainheat.clients.fvm.grid import Grid
from grainheat.clients.fvm.operators import BoundaryCondition as BC
from grainheat.clients.fvm.scene import load_scene
from grainheat.clients.fvm.simulation import run_scene
from grainheat.clients.fvm.solver import TransientSolver, solve_steady

from .test_scene_and_coupling import SCENES


def _layered(grid, k_low, k_high, y_interface):
    _, y = grid.centres()
    k = np.where(y < y_interface, k_low, k_high)
    return np.column_stack([k, k, np.zeros_like(k)])


def test_two_layer_slab_steady_is_exact_with_harmonic_faces():
    """Bottom 100 K, top 0 K, K = 1 below y = 0.5 and 10 above (interface on a face): the
    flux is q = 100 / (0.5/1 + 0.5/10) and T is linear in each layer; two-point fluxes with
    the two half cells in series reproduce it exactly. An arithmetic face mean would not."""
    grid = Grid.uniform(0.1, 1.0, 3, 20)
    bcs = {"left": BC(), "right": BC(), "bottom": BC("temperature", 100.0),
           "top": BC("temperature", 0.0)}
    t = solve_steady(grid, _layered(grid, 1.0, 10.0, 0.5), bcs)
    _, y = grid.centres()
    q = 100.0 / (0.5 / 1.0 + 0.5 / 10.0)
    exact = np.where(y < 0.5, 100.0 - q * y / 1.0, q * (1.0 - y) / 10.0)
    assert t == pytest.approx(exact, abs=1e-10)


def test_flux_side_steady_is_exact():
    """50 W/m² into the bottom, top held at 20 K, K = 4: T = 20 + 50 (L − y)/4, linear, so the
    discretization is exact."""
    grid = Grid.uniform(0.2, 0.5, 2, 10)
    bcs = {"left": BC(), "right": BC(), "bottom": BC("flux", 50.0),
           "top": BC("temperature", 20.0)}
    t = solve_steady(grid, [4.0, 4.0, 0.0], bcs)
    _, y = grid.centres()
    assert t == pytest.approx(20.0 + 50.0 * (0.5 - y) / 4.0, abs=1e-10)


def test_uniform_heat_source_gives_the_quadratic_shifted_by_the_boundary_half_cell():
    """Source Q in a slab, bottom insulated, top at 0 K: T = Q (L² − y²)/(2k). Interior
    two-point fluxes are exact for a quadratic; the top's half-cell flux puts every cell
    exactly Q h²/(8k) above it (h the cell height) — a known discrete answer."""
    q_source, k, length, ny = 3000.0, 2.0, 0.4, 16
    grid = Grid.uniform(0.1, length, 1, ny)
    bcs = {"left": BC(), "right": BC(), "bottom": BC(), "top": BC("temperature", 0.0)}
    t = solve_steady(grid, [k, k, 0.0], bcs, heat_source=q_source)
    _, y = grid.centres()
    h = length / ny
    exact = q_source * (length**2 - y**2) / (2 * k)
    assert t - exact == pytest.approx(np.full(ny, q_source * h * h / (8 * k)), abs=1e-9)


@pytest.mark.parametrize("scheme", ["euler", "bdf2"])
def test_full_tensor_linear_field_next_to_insulated_sides_stays_put(scheme):
    """K with K_xy ≠ 0; T = gx x + gy y with Kxx gx + Kxy gy = 0 has zero normal flux through
    the left and right sides (insulated) and a uniform flux through the top and bottom (given
    as flux conditions). It is steady, so a transient run from it must not move."""
    kxx, kyy, kxy = 30.0, 20.0, 8.0
    gy = 100.0
    gx = -kxy * gy / kxx
    qy = -(kxy * gx + kyy * gy)  # y component of the heat flux −K∇T, W/m²
    grid = Grid.uniform(1.0, 0.5, 12, 6)
    x, y = grid.centres()
    t0 = 50.0 + gx * x + gy * y
    bcs = {"left": BC(), "right": BC(), "bottom": BC("flux", qy), "top": BC("flux", -qy)}
    solver = TransientSolver(grid, 2e5, [kxx, kyy, kxy], bcs, t0, 10.0, scheme=scheme)
    for _ in range(20):
        solver.step()
    assert solver.temperature == pytest.approx(t0, abs=1e-9)


def test_scene_inputs_from_npz_files_equal_the_same_tables(tmp_path):
    """A microstructure and a K field given as .npz arrays [ny, nx] give the same answer as the
    same values given as sub-region tables."""
    scene, base = load_scene(SCENES / "baseline_isotropic.toml")
    ny, nx = scene.grid.ny, scene.grid.nx
    rows, cols = 2, 10
    rng = np.random.default_rng(7)
    eta = rng.uniform(0.11, 0.15, (rows, cols))
    f = rng.uniform(-0.05, 0.05, (rows, cols))
    kxx, kyy = rng.uniform(18, 30, (rows, cols)), rng.uniform(18, 30, (rows, cols))
    cell = lambda table: np.kron(table, np.ones((ny // rows, nx // cols)))  # noqa: E731
    np.savez(tmp_path / "micro.npz", porosity=cell(eta), fabric=cell(f))
    np.savez(tmp_path / "k.npz", kxx=cell(kxx), kyy=cell(kyy), kxy=np.zeros((ny, nx)))
    from grainheat.clients.fvm.scene import ConductivitySpec, MicrostructureSpec

    from_files = scene.model_copy(update={
        "microstructure": MicrostructureSpec(kind="file", path="micro.npz"),
        "conductivity": ConductivitySpec(provider="field", path="k.npz")})
    from_tables = scene.model_copy(update={
        "microstructure": MicrostructureSpec(kind="subregions", porosity=eta.tolist(),
                                             fabric=f.tolist()),
        "conductivity": ConductivitySpec(provider="field", kxx=kxx.tolist(),
                                         kyy=kyy.tolist(), kxy=0.0)})
    a, b = run_scene(from_files, tmp_path), run_scene(from_tables, base)
    assert a["probes_k"] == b["probes_k"] and a["mean_temperature_k"] == b["mean_temperature_k"]
    assert a["mean_temperature_k"]["500"] != pytest.approx(52.606141, abs=0.01)  # not uniform


@pytest.mark.parametrize("what", ["fabric", "conductivity"])
def test_online_update_detects_fabric_only_and_k_only_changes(what):
    """Change only the fabric (or only k) of 3 cells: exactly those 3 are sent, and the field
    they get back is the provider's answer for their new inputs."""
    grid = Grid.uniform(1.0, 0.2, 10, 2)
    bcs = {"left": BC(), "right": BC(), "top": BC(), "bottom": BC("temperature", 100.0)}
    sent = []

    def fn(porosity, fabric, k):
        sent.append(porosity.size)
        f = fabric[:, 0] - fabric[:, 1]
        return np.column_stack([k * (0.2 + f), k * (0.2 - f), np.zeros_like(k)])

    micro = Microstructure.build(grid.n, 0.13, 0.0, 100.0)
    loop = OnlineCoupling.start(FunctionProvider(fn), micro, 2650.0, 100.0, grid=grid, bcs=bcs,
                                temperature=0.0, dt=1.0)
    changed = np.array([2, 7, 15])
    fabric = np.zeros(grid.n)
    k = np.full(grid.n, 100.0)
    if what == "fabric":
        fabric[changed] = 0.05
    else:
        k[changed] = 150.0
    assert loop.update(Microstructure.build(grid.n, 0.13, fabric, k)) == 3
    assert sent == [grid.n, 3]
    f = fabric[changed]
    expected = np.column_stack([k[changed] * (0.2 + f), k[changed] * (0.2 - f), np.zeros(3)])
    assert loop.field[changed] == pytest.approx(expected, rel=1e-15)
    assert loop.solver.stats.assemblies == 2
