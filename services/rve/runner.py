"""One RVE as a command runs it: a validated spec, a progress bar, and its files (used by
``grainheat rve`` and by the scenes that make an RVE)."""
from __future__ import annotations

from pathlib import Path

from pydantic import ValidationError

from ..contracts.errors import ParameterError, describe_validation_error
from ..contracts.limits import MAX_RVE_STEPS

# rve/cli.py imports this module at `grainheat --help`: the RVE protocol (numba, scipy), tqdm,
# numpy and h5py are imported in the functions that use them

FLAGS = {"particles": "--particles", "porosity": "--porosity", "ratio": "--ratio",
         "seed": "--seed"}


def make_spec(**values):
    """An :class:`RveSpec`, with a bad value reported as :class:`ParameterError` naming the
    command line flag that gave it."""
    from .protocol import RveSpec  # noqa: PLC0415 (start-up of --help: numba, scipy)

    try:
        return RveSpec(**values)
    except ValidationError as err:
        errors = err.errors()
        if errors and not errors[0]["loc"]:  # RveSpec's own check over several fields, run
            # once every field passed: its message starts with the field it names
            message = "; ".join(e["msg"].removeprefix("Value error, ") for e in errors)
            for field, flag in FLAGS.items():
                if message.startswith(f"{field}: ") and field in values:
                    message = flag + message[len(field):]
        else:
            message = describe_validation_error(RveSpec, err, FLAGS)
        raise ParameterError(message) from None


class PhaseBar:
    """tqdm bar of steps with the phase and the porosity now / target."""

    def __init__(self, target: float, desc: str = "rve"):
        from tqdm import tqdm  # noqa: PLC0415 (start-up of --help)

        self.target = target
        self.bar = tqdm(desc=desc, unit="step", unit_scale=True, leave=False)

    def __call__(self, phase: str, steps: int, eta: float | None) -> None:
        now = "not armed" if eta is None else f"{eta:.4f}"
        self.bar.set_postfix_str(f"{phase}, η {now} → {self.target:.4f}", refresh=False)
        self.bar.update(steps)

    def close(self) -> None:
        self.bar.close()


def run_with_bar(args):
    """The RVE of ``args.particles, .porosity, .ratio, .seed``, with the phase progress bar,
    within the step budget ``args.max_steps`` (default :data:`MAX_RVE_STEPS`): a spec whose
    estimate is above it is refused before any work."""
    from .protocol import check_step_budget, run_rve  # noqa: PLC0415 (start-up of --help: numba, scipy)

    spec = make_spec(particles=args.particles, porosity=args.porosity, ratio=args.ratio,
                     seed=args.seed)
    max_steps = getattr(args, "max_steps", None) or MAX_RVE_STEPS
    check_step_budget(spec, max_steps)
    bar = PhaseBar(spec.porosity)
    try:
        return run_rve(spec, progress=bar, max_steps=max_steps)
    finally:
        bar.close()


def write_files(result, out: Path) -> dict:
    """``out/rve.h5`` (final packing, contacts), ``out/rve.png`` (Fig. 4) and
    ``out/rve_particles.vtu`` (the disks as VTK particles for ParaView: radius, internal)."""
    from .figures import plot_rve  # noqa: PLC0415 (start-up of --help: numpy)
    from .h5 import save_rve  # noqa: PLC0415 (start-up of --help: h5py)
    from .vtk import write_particles  # noqa: PLC0415 (start-up of --help: numpy)

    return {"packing": str(save_rve(out / "rve.h5", result)),
            "figure": str(plot_rve(result, out / "rve.png")),
            "particles": str(write_particles(out / "rve_particles.vtu", result.position,
                                             result.radius,
                                             internal=result.homogenized.internal))}
