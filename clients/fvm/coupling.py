"""The online coupling loop: keep the FVM's tensor field in step with the microstructure.

A provider maps per-cell inputs — porosity η, fabric F = (Fxx, Fyy, Fxy), the material
conductivity k and, where the scene gives them, the stress σ = (σxx, σyy, σxy) in Pa and the
coordination z (contacts per disk) — to the cell's conductivity tensor K = (Kxx, Kyy, Kxy) in
W/(m·K) (docs/method.md §0: K = k·K̃). A surrogate whose inputs derive from the stress
(issue 21) needs it: without, the providers raise :class:`MissingStress`, which names
``microstructure.stress``; one of the coordination :class:`MissingCoordination`, naming
``microstructure.coordination``.

At every online update the loop sends the provider only the cells whose inputs changed since
the last update, re-assembles and re-factorizes only when K (or ρc_p) changed, and counts
queries, cells sent, factorizations and the time in each.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from .solver import TransientSolver


class MissingInput(ValueError):
    """The surrogate needs a per-cell input the microstructure does not give."""


class MissingStress(MissingInput):
    """The surrogate's inputs derive from the stress and the microstructure gives none."""


class MissingCoordination(MissingInput):
    """The surrogate has a coordination column and the microstructure gives none."""


@dataclass(frozen=True)
class Microstructure:
    """Per-cell inputs: porosity [n], fabric [n, 3] (Fxx, Fyy, Fxy), k W/(m·K) [n] and,
    optionally, the stress [n, 3] (σxx, σyy, σxy) in Pa, compression positive, in the
    fabric's axes, and the coordination z [n] (contacts per disk, ≥ 0) (None: not given)."""

    porosity: np.ndarray
    fabric: np.ndarray
    conductivity: np.ndarray
    stress: np.ndarray | None = None
    coordination: np.ndarray | None = None

    @classmethod
    def build(cls, n: int, porosity, fabric, conductivity, stress=None,
              coordination=None) -> Microstructure:
        """Broadcast inputs; a scalar fabric f means F = diag((1 + f)/2, (1 − f)/2); a
        stress is one row (σxx, σyy, σxy) for every cell or one per cell, a coordination
        one number or one per cell."""
        eta = np.broadcast_to(np.asarray(porosity, float), (n,)).copy()
        fab = np.asarray(fabric, float)
        if fab.ndim == 0 or (fab.ndim == 1 and fab.shape[0] == n and n != 3):
            f = np.broadcast_to(fab, (n,))
            fab = np.column_stack([(1 + f) / 2, (1 - f) / 2, np.zeros(n)])
        fab = np.broadcast_to(fab, (n, 3)).copy()
        k = np.broadcast_to(np.asarray(conductivity, float), (n,)).copy()
        sig = None
        if stress is not None:
            sig = np.asarray(stress, float)
            if sig.shape[-1:] != (3,) or sig.ndim > 2:
                raise ValueError(f"stress: one [σxx, σyy, σxy] (Pa) for all cells or one per "
                                 f"cell, got shape {list(sig.shape)}")
            sig = np.broadcast_to(sig, (n, 3)).copy()
        z = None
        if coordination is not None:
            z = np.asarray(coordination, float)
            if z.ndim > 1 or (z.ndim == 1 and z.shape[0] not in (1, n)):
                raise ValueError(f"coordination: one number for all cells or one per cell, "
                                 f"got shape {list(z.shape)}")
            z = np.broadcast_to(z, (n,)).copy()
        micro = cls(eta, fab, k, sig, z)
        micro.check()
        return micro

    def check(self) -> None:
        bad = ~np.isfinite(self.porosity) | (self.porosity <= 0) | (self.porosity >= 1)
        if np.any(bad):
            raise ValueError(f"porosity must be in (0, 1); not in cells "
                             f"{np.nonzero(bad)[0][:10].tolist()}")
        if not np.all(np.isfinite(self.fabric)):
            raise ValueError("fabric must be finite")
        if np.any(~np.isfinite(self.conductivity) | (self.conductivity <= 0)):
            raise ValueError("material conductivity k must be finite and > 0 W/(m·K)")
        if self.stress is not None:
            bad = ~np.all(np.isfinite(self.stress), axis=1) \
                | ~(self.stress[:, 0] + self.stress[:, 1] > 0)
            if np.any(bad):
                raise ValueError(f"stress must be finite with a mean stress (σxx + σyy)/2 > 0 "
                                 f"Pa (compression positive); not in cells "
                                 f"{np.nonzero(bad)[0][:10].tolist()}")
        if self.coordination is not None:
            bad = ~(np.isfinite(self.coordination) & (self.coordination >= 0))
            if np.any(bad):
                raise ValueError(f"coordination must be finite and ≥ 0 (contacts per disk); "
                                 f"not in cells {np.nonzero(bad)[0][:10].tolist()}")

    @property
    def scalar_fabric(self) -> np.ndarray:
        """f = Fxx − Fyy, [n]."""
        return self.fabric[:, 0] - self.fabric[:, 1]

    def changed_cells(self, other: Microstructure | None, tolerance: float = 0.0) -> np.ndarray:
        """Cells whose η or a fabric component differs from ``other`` by more than
        ``tolerance`` (0: any change), whose k differs, or whose stress components moved by
        more than ``tolerance`` times the cell's last mean stress (relative: Pa are not η's
        units), or whose coordination moved by more than ``tolerance`` (dimensionless, as η)
        — all cells if there is no ``other``, or if one of the two has a stress (or a
        coordination) and the other none."""
        if other is None or (self.stress is None) != (other.stress is None) \
                or (self.coordination is None) != (other.coordination is None):
            return np.arange(self.porosity.size)
        diff = ((np.abs(self.porosity - other.porosity) > tolerance)
                | np.any(np.abs(self.fabric - other.fabric) > tolerance, axis=1)
                | (self.conductivity != other.conductivity))
        if self.stress is not None and other.stress is not None:
            scale = 0.5 * np.abs(other.stress[:, 0] + other.stress[:, 1])
            diff |= np.any(np.abs(self.stress - other.stress) > tolerance * scale[:, None],
                           axis=1)
        if self.coordination is not None and other.coordination is not None:
            diff |= np.abs(self.coordination - other.coordination) > tolerance
        return np.nonzero(diff)[0]

    def with_cells(self, cells: np.ndarray, other: Microstructure) -> Microstructure:
        """This microstructure with ``cells`` taken from ``other``."""
        porosity, fabric, k = self.porosity.copy(), self.fabric.copy(), self.conductivity.copy()
        porosity[cells], fabric[cells], k[cells] = (other.porosity[cells], other.fabric[cells],
                                                    other.conductivity[cells])
        stress = None
        if other.stress is not None:
            stress = other.stress.copy() if self.stress is None else self.stress.copy()
            stress[cells] = other.stress[cells]
        z = None
        if other.coordination is not None:
            z = other.coordination.copy() if self.coordination is None \
                else self.coordination.copy()
            z[cells] = other.coordination[cells]
        return Microstructure(porosity, fabric, k, stress, z)

    def extra_inputs(self, cells: np.ndarray) -> dict:
        """``{"stress": σ [m, 3], "coordination": z [m]}`` of ``cells`` for a provider's
        call, each only where the microstructure has it (so a provider that takes neither is
        called as before)."""
        extra = {} if self.stress is None else {"stress": self.stress[cells]}
        if self.coordination is not None:
            extra["coordination"] = self.coordination[cells]
        return extra


class ConductivityProvider(Protocol):
    """Maps the inputs of some cells to their K = (Kxx, Kyy, Kxy), W/(m·K), [m, 3]. The loop
    passes ``stress=`` (σ [m, 3], Pa) and ``coordination=`` (z [m]) only when the
    microstructure has them."""

    def conductivity(self, cells: np.ndarray, porosity: np.ndarray, fabric: np.ndarray,
                     k: np.ndarray, stress: np.ndarray | None = None,
                     coordination: np.ndarray | None = None) -> np.ndarray: ...


class FieldProvider:
    """A given tensor field (e.g. directly homogenized from a DEM): K per cell, [n, 3]."""

    def __init__(self, field: np.ndarray):
        self.field = np.asarray(field, dtype=float)

    def conductivity(self, cells, porosity, fabric, k, stress=None, coordination=None):
        return self.field[cells]


class FunctionProvider:
    """K from a Python function ``fn(porosity [m], fabric [m, 3], k [m]) -> K [m, 3]`` (with
    a stress in the microstructure: ``fn(porosity, fabric, k, stress=σ [m, 3])``; with a
    coordination, ``coordination=z [m]`` too)."""

    def __init__(self, fn):
        self.fn = fn

    def conductivity(self, cells, porosity, fabric, k, stress=None, coordination=None):
        extra = {} if stress is None else {"stress": stress}
        if coordination is not None:
            extra["coordination"] = coordination
        return np.asarray(self.fn(porosity, fabric, k, **extra), dtype=float)


class OutsideValidity(ValueError):
    """``outside = "reject"``: some cells lie outside the surrogate's validity region (bad
    input, exit 2). ``cells`` [m] and, where known, the watch's worst case."""

    def __init__(self, message: str, watch: ValidityWatch):
        super().__init__(message)
        self.watch = watch


class ValidityWatch:
    """The cells a surrogate answered for outside its validity region (the convex hull of
    its training (η, f)), over every query of a run: which cells, how many answers, and the
    farthest one — its inputs, the region's nearest point and the distance in the (η, f)
    plane (None where the provider cannot tell, e.g. a service that does not say)."""

    def __init__(self, policy: str):
        self.policy = policy
        self.flagged = np.zeros(0, dtype=bool)  # per cell index
        self.answers = 0  # flagged answers over all queries (a cell sent twice counts twice)
        self.worst: dict | None = None

    def record(self, cells, points: np.ndarray, inside: np.ndarray,
               nearest: np.ndarray | None = None) -> None:
        """One query: ``cells`` [m], their (η, f) ``points`` [m, 2], the ``inside`` flags
        [m] and, for the outside ones, the region's ``nearest`` points [k, 2]."""
        out = ~np.asarray(inside, dtype=bool)
        if not np.any(out):
            return
        index = np.asarray(cells, dtype=np.int64)[out]
        if index.max() >= self.flagged.size:
            grown = np.zeros(int(index.max()) + 1, dtype=bool)
            grown[:self.flagged.size] = self.flagged
            self.flagged = grown
        self.flagged[index] = True
        self.answers += int(index.size)
        points = np.asarray(points, dtype=float)[out]
        if nearest is None:
            if self.worst is None:
                self.worst = _point(index[0], points[0], None, None)
            return
        nearest = np.asarray(nearest, dtype=float).reshape(-1, 2)
        distance = np.hypot(*(points - nearest).T)
        j = int(np.argmax(distance))
        if self.worst is None or self.worst["distance"] is None \
                or distance[j] > self.worst["distance"]:
            self.worst = _point(index[j], points[j], nearest[j], float(distance[j]))

    @property
    def cells(self) -> np.ndarray:
        """The flagged cells, in order."""
        return np.nonzero(self.flagged)[0]


def _point(cell, point, nearest, distance) -> dict:
    return {"cell": int(cell), "porosity": float(point[0]), "f": float(point[1]),
            "nearest": None if nearest is None else {"porosity": float(nearest[0]),
                                                     "f": float(nearest[1])},
            "distance": distance}


def _surrogate_points(porosity, fabric: np.ndarray,
                      stress: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(the surrogate's argument: f [m] or F [m, 3], its (η, f) points [m, 2]): f = Fxx − Fyy
    where Fxy = 0 (and, with a stress, σxy = 0: the axes are the frame), else f in the
    fabric's principal frame (the full tensor: the service rotates the stress into that
    frame, and takes the stress's own where the fabric is isotropic)."""
    porosity = np.asarray(porosity, dtype=float).ravel()
    if np.all(fabric[:, 2] == 0) and (stress is None or np.all(np.asarray(stress)[:, 2] == 0)):
        f = fabric[:, 0] - fabric[:, 1]
        return f, np.column_stack([porosity, f])
    from grainheat.services.inference.surrogate import principal_frame  # noqa: PLC0415 (the serve extra: onnxruntime)

    return fabric, np.column_stack([porosity, principal_frame(fabric)[0]])


def _missing_stress(detail: str) -> MissingStress:
    return MissingStress(f"microstructure.stress: the surrogate needs the stress [σxx, σyy, "
                         f"σxy] (Pa) per cell, and the scene gives none ({detail})")


def _missing_coordination(detail: str) -> MissingCoordination:
    return MissingCoordination(f"microstructure.coordination: the surrogate needs the "
                               f"coordination z (contacts per disk) per cell, and the scene "
                               f"gives none ({detail})")


class OnnxProvider:
    """The surrogate in-process (onnxruntime, no server): K from (η, F, k) and, for a model
    of the stress, σ, for one of the coordination, z.

    Scalar-fabric cells (Fxy = 0) are evaluated at f = Fxx − Fyy (the stress in the axes);
    cells with Fxy ≠ 0 in the fabric's principal frame, the stress rotated into it
    (:mod:`services.inference.surrogate`). ``outside`` says what
    happens outside the validity region; ``cells_outside`` counts the flagged answers and
    ``validity`` (:class:`ValidityWatch`) says which cells and how far from the region,
    computed from the card's region (its hull and projection).
    """

    def __init__(self, model_path, outside: str = "clamp"):
        from grainheat.services.inference.surrogate import Surrogate  # noqa: PLC0415 (the serve extra: onnxruntime)

        self.surrogate = Surrogate(model_path)
        self.outside = outside
        self.validity = ValidityWatch(outside)

    @property
    def cells_outside(self) -> int:
        return self.validity.answers

    def conductivity(self, cells, porosity, fabric, k, stress=None, coordination=None):
        from grainheat.services.inference.surrogate import (  # noqa: PLC0415 (the serve extra: onnxruntime)
            MissingInputError,
            OutsideValidityError,
        )

        fabric = np.asarray(fabric, dtype=float)
        arg, points = _surrogate_points(porosity, fabric, stress)
        region = self.surrogate.region
        try:
            tensor, inside = self.surrogate.conductivity(porosity, arg, k, self.outside,
                                                         stress, coordination)
        except MissingInputError as err:
            missing = _missing_coordination if err.field == "coordination" else _missing_stress
            raise missing(str(err)) from None
        except OutsideValidityError as err:  # its items: outside in any column
            inside = np.ones(points.shape[0], dtype=bool)
            inside[err.items] = False
            self.validity.record(cells, points, inside, region.project(points[~inside]))
            raise OutsideValidity("conductivity.outside = 'reject': cells outside the "
                                  "surrogate's validity region", self.validity) from None
        if not np.all(inside):
            self.validity.record(cells, points, inside, region.project(points[~inside]))
        return tensor


class HttpProvider:
    """The inference service over HTTP (``clients/api``): the same answers as
    :class:`OnnxProvider` for the same model, from any process or machine."""

    def __init__(self, url: str, token: str | None = None, outside: str = "clamp"):
        from grainheat.clients.api.client import ConductivityClient  # noqa: PLC0415 (the serve extra: httpx)

        self.client = ConductivityClient(url, token=token, binary_from=1)  # binary: no parsing
        self.outside = outside
        self.validity = ValidityWatch(outside)
        self.model_sha256 = None

    @property
    def cells_outside(self) -> int:
        return self.validity.answers

    def conductivity(self, cells, porosity, fabric, k, stress=None, coordination=None):
        import httpx  # noqa: PLC0415 (the serve extra)

        from grainheat.clients.api.client import ApiError, ServiceUnreachable  # noqa: PLC0415 (the serve extra: httpx)

        fabric = np.asarray(fabric, dtype=float)
        arg, points = _surrogate_points(porosity, fabric, stress)
        try:
            answer = self.client.conductivity(porosity, arg, k, self.outside, stress=stress,
                                              coordination=coordination)
        except ServiceUnreachable as err:  # nothing listens there: the scene's URL is wrong
            raise ValueError(f"conductivity.url: {err}") from None
        except httpx.HTTPError as err:  # cut off, after the client's retries
            raise ValueError(f"conductivity.url: cannot query the inference service "
                             f"({type(err).__name__}: {err})") from None
        except ApiError as err:
            if err.status == 422 and stress is None and "needs 'stress'" in str(err):
                raise _missing_stress(f"the service: {err}") from None
            if err.status == 422 and coordination is None and "needs 'coordination'" in str(err):
                raise _missing_coordination(f"the service: {err}") from None
            if err.status == 422 and self.outside != "clamp":  # refused outside its region
                raise OutsideValidity(f"conductivity.outside = '{self.outside}': the service "
                                      f"refused ({err})", self.validity) from None
            raise
        # the service's nearest points where it sends them (its clamped inputs)
        clamped = getattr(answer, "clamped", None)
        inside = np.asarray(answer.inside, dtype=bool)
        nearest = None if clamped is None else np.asarray(clamped, float).reshape(-1, 2)[~inside]
        self.validity.record(cells, points, inside, nearest)
        self.model_sha256 = answer.model_sha256
        return answer.conductivity

    def close(self) -> None:
        self.client.close()


@dataclass
class CouplingReport:
    """What the online loop did."""

    updates: int = 0
    queries: int = 0
    cells_sent: int = 0
    time_query: float = 0.0
    sent_per_update: list = field(default_factory=list)
    # per online update after the start: {"cells_sent", "query_s", "assembly_s",
    # "factorization_s", "refactorized"}
    per_update: list = field(default_factory=list)


def rho_cp_of(micro: Microstructure, density: float, heat_capacity: float) -> np.ndarray:
    """Effective inertia ρc_p = ρs c_ps (1 − η), J/(m³·K) (docs/method.md §5, air neglected)."""
    return density * heat_capacity * (1.0 - micro.porosity)


class OnlineCoupling:
    """Keeps ``solver``'s K (and ρc_p) in step with a microstructure via ``provider``."""

    def __init__(self, solver: TransientSolver, provider: ConductivityProvider,
                 density: float, heat_capacity: float):
        self.solver, self.provider = solver, provider
        self.density, self.heat_capacity = density, heat_capacity
        self.current: Microstructure | None = None
        self.field = np.array(solver.conductivity)
        self.report = CouplingReport()

    @classmethod
    def start(cls, provider: ConductivityProvider, micro: Microstructure, density: float,
              heat_capacity: float, **solver_args) -> OnlineCoupling:
        """Query every cell once, then build the solver on that field (one assembly)."""
        cells = np.arange(micro.porosity.size)
        t0 = time.perf_counter()
        k = np.asarray(provider.conductivity(cells, micro.porosity, micro.fabric,
                                             micro.conductivity, **micro.extra_inputs(cells)),
                       dtype=float)
        elapsed = time.perf_counter() - t0
        solver = TransientSolver(rho_cp=rho_cp_of(micro, density, heat_capacity),
                                 conductivity=k, **solver_args)
        loop = cls(solver, provider, density, heat_capacity)
        loop.current = micro
        loop.report = CouplingReport(updates=1, queries=1, cells_sent=cells.size,
                                     time_query=elapsed, sent_per_update=[int(cells.size)])
        return loop

    def update(self, micro: Microstructure, tolerance: float = 0.0,
               resend_all: bool = False, factorize: bool = True) -> int:
        """Apply a microstructure; returns the number of cells sent to the provider.

        Only the cells whose inputs moved by more than ``tolerance`` from what was last sent
        for them are sent (``resend_all``: every cell, the recompute-everything reference);
        the others keep their last K and ρc_p, so drift below the tolerance accumulates until
        it is sent. K and ρc_p change only for the sent cells; the solver re-assembles and
        re-factorizes only when something changed, at once (``factorize``; an
        error-controlled run factorizes per step size instead), so the cost is in this update.
        """
        cells = (np.arange(micro.porosity.size) if resend_all
                 else micro.changed_cells(self.current, tolerance))
        self.report.updates += 1
        self.report.sent_per_update.append(int(cells.size))
        entry = {"cells_sent": int(cells.size), "query_s": 0.0, "assembly_s": 0.0,
                 "factorization_s": 0.0, "refactorized": False}
        if cells.size:
            t0 = time.perf_counter()
            k = self.provider.conductivity(cells, micro.porosity[cells], micro.fabric[cells],
                                           micro.conductivity[cells], **micro.extra_inputs(cells))
            entry["query_s"] = time.perf_counter() - t0
            self.report.time_query += entry["query_s"]
            self.report.queries += 1
            self.report.cells_sent += int(cells.size)
            k = np.asarray(k, dtype=float)
            if k.shape != (cells.size, 3) or not np.all(np.isfinite(k)):
                raise ValueError(f"the provider returned {k.shape} (finite: "
                                 f"{bool(np.all(np.isfinite(k)))}), expected ({cells.size}, 3)")
            self.field[cells] = k
            sent = micro if self.current is None else self.current.with_cells(cells, micro)
            stats = self.solver.stats
            assembly, factorization = stats.time_assembly, stats.time_factorization
            changed = self.solver.set_conductivity(self.field)
            changed |= self.solver.set_capacity(rho_cp_of(sent, self.density,
                                                          self.heat_capacity))
            if changed and factorize:
                self.solver.prepare()
            entry.update(assembly_s=stats.time_assembly - assembly,
                         factorization_s=stats.time_factorization - factorization,
                         refactorized=bool(changed))
            self.current = sent
        self.report.per_update.append(entry)
        return int(cells.size)
