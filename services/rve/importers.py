"""Packings made elsewhere: LAMMPS data and dump files, LIGGGHTS dumps, CSV (docs/formats.md).

:func:`read_packing` turns a file of any of these formats (or our HDF5,
:func:`.packing.load_packing`) into a :class:`.packing.Packing` in metres:

- **lammps-data**: a ``write_data`` file of ``atom_style sphere`` (LAMMPS) or ``granular``
  (LIGGGHTS): ``Atoms`` rows ``id type diameter density x y z [ix iy iz]``; the box from
  ``xlo xhi`` / ``ylo yhi``.
- **lammps-dump** / **liggghts**: a text ``dump custom`` (``ITEM: TIMESTEP`` …
  ``ITEM: BOX BOUNDS`` … ``ITEM: ATOMS id type x y z radius …``), columns in any order,
  ``x``/``xs``/``xu``/``xsu`` coordinates and ``radius`` or ``diameter``; the last frame
  unless another is asked for; ``ITEM: UNITS`` (``dump_modify units yes``) is honoured.
- **csv**: a header naming ``x``, ``y`` and ``r`` (or ``radius``, ``diameter``), other
  columns ignored; a ``# box x0 x1 y0 y1`` comment gives the walls, ``# units mm`` the unit.

Every format is 2-D: the disks' centres must lie in one plane (``z`` constant). The walls are
the ``box`` argument if given, else the file's box, else (a CSV without one) the disks'
bounding box; every centre must lie inside them. The contacts are the overlapping pairs
(d < r_i + r_j, :func:`.homogenize.overlap_pairs`), since none of these formats stores them.
The material is the reference one (docs/method.md §1) unless one is given: the files carry
no stiffness or conductivity (a data file's density column is not used).

Units: LAMMPS files carry none, so they are stated (``units``: a LAMMPS ``units`` style or a
length unit) and converted to metres; LAMMPS ``si`` is metres, ``cgs`` centimetres, ``micro``
micrometres, ``nano`` nanometres, ``real``/``metal`` ångströms, ``electron`` bohr; ``lj`` is
dimensionless and refused. The default is ``si``.

A malformed file is a :class:`PackingFileError` (a ``ValueError``): one line that names the
file and the line. No well-kept reader fits: lammpsio (0.9) reads only the atomic, charge,
molecular and full data styles and drops a dump's ``radius`` column, and the larger readers
(ASE, MDAnalysis, OVITO) would make an atomistic toolkit a core dependency for a few columns.
"""
from __future__ import annotations

import csv
import json
import math
import os
import re
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cli_common import from_flags
from ..dem.params import Material
from .homogenize import overlap_pairs
from .packing import Packing, described_spec, load_packing
from .packing_flags import FORMATS, material_stated

# metres per length unit: LAMMPS ``units`` styles and plain length units
LENGTH_UNITS = {"si": 1.0, "m": 1.0, "cgs": 1e-2, "cm": 1e-2, "mm": 1e-3, "micro": 1e-6,
                "um": 1e-6, "µm": 1e-6, "nano": 1e-9, "nm": 1e-9, "real": 1e-10,
                "metal": 1e-10, "angstrom": 1e-10, "electron": 5.29177210903e-11}
PLANE_TOLERANCE = 1e-6  # z may vary by this fraction of the box size (a 2-D packing's z)
SPHERE_STYLES = ("sphere", "granular")  # LAMMPS, LIGGGHTS: id type diameter density x y z
DATA_SECTIONS = ("Atoms", "Velocities", "Masses", "Ellipsoids", "Lines", "Triangles", "Bodies",
                 "Bonds", "Angles", "Dihedrals", "Impropers", "Pair Coeffs", "PairIJ Coeffs",
                 "Bond Coeffs", "Angle Coeffs", "Dihedral Coeffs", "Improper Coeffs",
                 "BondBond Coeffs", "BondAngle Coeffs", "MiddleBondTorsion Coeffs",
                 "EndBondTorsion Coeffs", "AngleTorsion Coeffs", "AngleAngleTorsion Coeffs",
                 "BondBond13 Coeffs", "AngleAngle Coeffs", "Type Labels", "Atom Type Labels")


class PackingFileError(ValueError):
    """A packing file that cannot be read; the message names the file and the line."""

    def __init__(self, path: Path | str, line: int | None, message: str):
        where = f"{path}, line {line}" if line is not None else f"{path}"
        super().__init__(f"{where}: {message}")
        self.path, self.line = str(path), line


@dataclass
class RawPacking:
    """What a reader found, in the file's length unit: centres [n, 3] (z kept for the plane
    check), radii [n], the box (x0, x1, y0, y1) or None, and notes for the provenance."""

    position: np.ndarray
    radius: np.ndarray
    box: tuple[float, float, float, float] | None
    first_line: int  # line of the first disk, for the messages
    lines: np.ndarray | None = None  # line of each disk, [n], where known
    units: str | None = None  # the unit the file states, if any
    notes: dict = field(default_factory=dict)


# ------------------------------------------------------------------------------ formats

def detect_format(path: Path) -> str:
    """The format of ``path`` from its first bytes (HDF5 signature, ``ITEM:``, a data file's
    ``atoms`` line) or, failing that, its suffix."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            head = f.read(8192)
    except OSError as err:
        raise PackingFileError(path, None, f"cannot read it ({err.strerror})") from None
    if head.startswith(b"\x89HDF\r\n\x1a\n"):
        return "h5"
    text = head.decode("utf-8", errors="replace")
    lines = [ln.strip() for ln in text.splitlines()]
    if any(ln.startswith("ITEM:") for ln in lines[:3]):
        return "lammps-dump"
    if any(_header_key(ln) == "atoms" for ln in lines[1:40]):
        return "lammps-data"
    if path.suffix.lower() in (".csv", ".txt"):
        return "csv"
    if path.suffix.lower() in (".data", ".lmp"):
        return "lammps-data"
    if path.suffix.lower() in (".dump", ".lammpstrj", ".liggghts"):
        return "lammps-dump"
    raise PackingFileError(path, None, "unknown packing format: give --format (one of "
                                       + ", ".join(FORMATS[1:]) + ")")


def _header_key(line: str) -> str | None:
    """``atoms`` for a data-file header line such as ``13500 atoms``."""
    words = line.split("#", 1)[0].split()
    if len(words) == 2 and words[0].isdigit():
        return words[1]
    return None


def _number(text: str, path: Path, line: int, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise PackingFileError(path, line, f"{what}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise PackingFileError(path, line, f"{what}: {text!r} is not finite")
    return value


def _rows(path: Path, rows: Sequence[list[str]], first: int, what: str,
          line_numbers: Sequence[int] | None = None) -> np.ndarray:
    """``rows`` of words as a float array; a bad number is named by its line."""
    try:
        out = np.array(rows, dtype=float)
        if np.all(np.isfinite(out)):
            return out
    except ValueError:
        pass
    for k, words in enumerate(rows):
        line = line_numbers[k] if line_numbers is not None else first + k
        for word in words:
            _number(word, path, line, what)
    raise AssertionError("unreachable")  # pragma: no cover


def read_lammps_data(path: Path) -> RawPacking:
    """A LAMMPS (``atom_style sphere``) or LIGGGHTS (``granular``) data file."""
    path = Path(path)
    lines = _text_lines(path)
    if not lines:
        raise PackingFileError(path, None, "empty")
    stated = re.search(r"units\s*=\s*(\w+)", lines[0])  # write_data's title says them
    box: dict[str, tuple[float, float]] = {}
    count = count_line = None
    section = style = None
    atoms: list[list[str]] = []
    atom_lines: list[int] = []
    for number, raw in enumerate(lines[1:], start=2):  # the first line is a title
        text = raw.split("#", 1)[0].strip()
        if not text:
            continue
        words = text.split()
        name = " ".join(words)
        if name in DATA_SECTIONS:
            section = name
            if name == "Atoms":
                comment = raw.split("#", 1)[1].strip() if "#" in raw else ""
                style = comment.split()[0] if comment else None
                if style is not None and style not in SPHERE_STYLES:
                    raise PackingFileError(path, number, f"Atoms # {style}: disks need atom_style "
                                           "sphere (LAMMPS) or granular (LIGGGHTS), whose rows "
                                           "are id type diameter density x y z")
            continue
        if section is None:  # the header
            if len(words) == 4 and words[2:] in (["xlo", "xhi"], ["ylo", "yhi"],
                                                  ["zlo", "zhi"]):
                lo = _number(words[0], path, number, words[2])
                hi = _number(words[1], path, number, words[3])
                if not hi > lo:
                    raise PackingFileError(path, number, f"{words[2]} {words[3]}: {lo} is not "
                                           f"below {hi}")
                box[words[2][0]] = (lo, hi)
            elif len(words) == 6 and words[3:] == ["xy", "xz", "yz"]:
                tilt = [_number(w, path, number, "tilt") for w in words[:3]]
                if any(tilt):
                    raise PackingFileError(path, number, "a triclinic box (xy xz yz not 0): "
                                           "the walls of a packing are axis-aligned")
            elif len(words) == 2 and words[1] == "atoms":
                count = int(_number(words[0], path, number, "atoms"))
                count_line = number
            elif len(words) >= 2 and words[0].replace(".", "", 1).isdigit():
                pass  # other counts (atom types, bonds, …) and header keywords
            else:
                raise PackingFileError(path, number, f"{text!r} is neither a header line nor a "
                                       "section name")
        elif section == "Atoms":
            if len(words) not in (7, 10):
                raise PackingFileError(path, number, f"{len(words)} columns; an Atoms row of "
                                       "atom_style sphere/granular is id type diameter density "
                                       "x y z [ix iy iz]")
            atoms.append(words[:7])
            atom_lines.append(number)
    if count is None:
        raise PackingFileError(path, None, "no 'N atoms' line in the header: not a LAMMPS data "
                               "file")
    if not atoms:
        raise PackingFileError(path, None, "no Atoms section")
    if len(atoms) != count:
        raise PackingFileError(path, count_line, f"the header says {count} atoms, the Atoms "
                               f"section has {len(atoms)}")
    if "x" not in box or "y" not in box:
        raise PackingFileError(path, None, "no 'xlo xhi' and 'ylo yhi' lines in the header")
    table = _rows(path, atoms, atom_lines[0], "Atoms", atom_lines)
    order = np.argsort(table[:, 0], kind="stable")
    line_numbers = np.asarray(atom_lines)[order]
    table = table[order]
    diameter = table[:, 2]
    bad = np.flatnonzero(diameter <= 0)
    if bad.size:
        raise PackingFileError(path, int(line_numbers[bad[0]]), "a diameter <= 0 (a point "
                               "particle): disks need atom_style sphere with diameters")
    return RawPacking(position=table[:, 4:7], radius=0.5 * diameter,
                      box=(*box["x"], *box["y"]), first_line=atom_lines[0], lines=line_numbers,
                      units=stated.group(1) if stated else None,
                      notes={"atom_style": style or "sphere (assumed: no style comment)"})


def read_lammps_dump(path: Path, frame: int = -1) -> RawPacking:
    """A text ``dump custom`` of LAMMPS or LIGGGHTS; ``frame`` indexes its snapshots
    (default the last)."""
    path = Path(path)
    lines = _text_lines(path)
    starts = [k for k, ln in enumerate(lines) if ln.startswith("ITEM: TIMESTEP")]
    if not starts:
        raise PackingFileError(path, 1, "no 'ITEM: TIMESTEP': not a LAMMPS/LIGGGHTS text dump")
    if not -len(starts) <= frame < len(starts):
        raise PackingFileError(path, None, f"frame {frame}: the dump has {len(starts)} "
                               f"snapshot(s)")
    k = starts[frame]
    end = starts[frame + 1] if frame not in (-1, len(starts) - 1) else len(lines)
    timestep = natoms = units = None
    box: list[tuple[float, float]] = []
    columns: list[str] | None = None
    atom_at = None
    while k < end:
        line = lines[k].strip()
        if not line.startswith("ITEM:"):
            raise PackingFileError(path, k + 1, f"expected an 'ITEM:' line, found {line[:60]!r}")
        item = line[5:].strip()
        if item.startswith("TIMESTEP"):
            timestep = int(_number(_at(lines, k + 1, path), path, k + 2, "TIMESTEP"))
            k += 2
        elif item.startswith("NUMBER OF ATOMS"):
            natoms = int(_number(_at(lines, k + 1, path), path, k + 2, "NUMBER OF ATOMS"))
            k += 2
        elif item.startswith("BOX BOUNDS"):
            triclinic = "xy" in item.split()
            for d in range(3):
                words = _at(lines, k + 1 + d, path).split()
                if len(words) != (3 if triclinic else 2):
                    raise PackingFileError(path, k + 2 + d, "a BOX BOUNDS line is 'lo hi' (or "
                                           "'lo hi tilt' for a triclinic box)")
                values = [_number(w, path, k + 2 + d, "BOX BOUNDS") for w in words]
                if triclinic and values[2] != 0.0:
                    raise PackingFileError(path, k + 2 + d, "a triclinic box (tilt not 0): "
                                           "the walls of a packing are axis-aligned")
                if not values[1] > values[0]:
                    raise PackingFileError(path, k + 2 + d, f"BOX BOUNDS: {values[0]} is not "
                                           f"below {values[1]}")
                box.append((values[0], values[1]))
            k += 4
        elif item.startswith("UNITS"):
            units = _at(lines, k + 1, path).strip()
            k += 2
        elif item.startswith("TIME"):
            k += 2
        elif item.startswith("ATOMS"):
            columns = item.split()[1:]
            atom_at = k + 1
            if natoms is None:
                raise PackingFileError(path, k + 1, "ITEM: ATOMS before ITEM: NUMBER OF ATOMS")
            k += 1 + natoms
        else:
            raise PackingFileError(path, k + 1, f"unknown item {item!r}")
    if columns is None or atom_at is None or natoms is None:
        raise PackingFileError(path, starts[frame] + 1, "the snapshot has no ITEM: ATOMS")
    if len(box) != 3:
        raise PackingFileError(path, starts[frame] + 1, "the snapshot has no ITEM: BOX BOUNDS")
    index: dict[str, int] = {}
    for c, name in enumerate(columns):  # the first of a repeated name (LIGGGHTS: type type)
        index.setdefault(name, c)
    coords = _coordinate_columns(index, path, atom_at)  # z may be None (a 2-D dump)
    size = "radius" if "radius" in index else "diameter" if "diameter" in index else None
    if size is None:
        raise PackingFileError(path, atom_at, "ITEM: ATOMS has no radius or diameter column "
                               f"(columns: {' '.join(columns)}): dump custom … radius")
    rows = lines[atom_at:atom_at + natoms]
    if len(rows) < natoms:
        raise PackingFileError(path, atom_at + len(rows), f"the file ends after "
                               f"{len(rows)} of {natoms} atoms")
    atom_words = [r.split() for r in rows]
    for j, w in enumerate(atom_words):
        if len(w) != len(columns):
            raise PackingFileError(path, atom_at + j + 1, f"{len(w)} values, ITEM: ATOMS names "
                                   f"{len(columns)} columns")
    present = [c for c in coords if c is not None]
    wanted = [index[c] for c in present] + [index[size]] + ([index["id"]] if "id" in index
                                                              else [])
    table = _rows(path, [[w[c] for c in wanted] for w in atom_words], atom_at + 1, "ATOMS")
    line_numbers = np.arange(atom_at + 1, atom_at + 1 + natoms)
    if "id" in index:
        order = np.argsort(table[:, -1], kind="stable")
        table, line_numbers = table[order], line_numbers[order]
    position = np.zeros((natoms, 3))
    for d, coord in enumerate(coords):
        if coord is None:
            continue
        column = table[:, present.index(coord)]
        lo, hi = box[d]
        position[:, d] = lo + column * (hi - lo) if coord[1:] in ("s", "su") else column
    radius = table[:, len(present)] * (0.5 if size == "diameter" else 1.0)
    bad = np.flatnonzero(radius <= 0)
    if bad.size:
        raise PackingFileError(path, int(line_numbers[bad[0]]), f"a {size} <= 0")
    return RawPacking(position=position, radius=radius, box=(*box[0], *box[1]),
                      first_line=atom_at + 1, lines=line_numbers, units=units,
                      notes={"timestep": timestep, "frame": frame if frame >= 0
                             else len(starts) + frame, "frames": len(starts),
                             "columns": columns})


def _coordinate_columns(index: dict, path: Path, line: int) -> list[str | None]:
    """The x, y, z column names: plain, unwrapped (u), scaled (s) or both (su); z None when
    a 2-D dump leaves it out."""
    out: list[str | None] = []
    for axis in "xyz":
        names = [axis + s for s in ("", "u", "s", "su") if axis + s in index]
        if not names:
            if axis == "z":  # a 2-D dump may leave z out
                out.append(None)
                continue
            raise PackingFileError(path, line, f"ITEM: ATOMS has no {axis} column ({axis}, "
                                   f"{axis}u, {axis}s or {axis}su)")
        out.append(names[0])
    return out


def read_csv(path: Path) -> RawPacking:
    """A CSV with a header naming x, y and r (or radius, diameter); ``# box x0 x1 y0 y1`` and
    ``# units U`` comments anywhere before the data."""
    path = Path(path)
    box: tuple[float, float, float, float] | None = None
    units = None
    header: list[str] | None = None
    rows: list[list[str]] = []
    numbers: list[int] = []
    for number, raw in enumerate(_text_lines(path), start=1):
        text = raw.strip()
        if not text:
            continue
        if text.startswith("#"):
            words = text[1:].replace(",", " ").replace(":", " ").replace("=", " ").split()
            key = words[0].lower() if words else ""
            if key in ("units", "box") and not (len(words) == 2 if key == "units"
                                                 else len(words) == 5):
                raise PackingFileError(path, number, "a units comment is '# units mm' and a "
                                       "box comment '# box x0 x1 y0 y1' (m or the units)")
            if words and words[0].lower() == "box":
                if len(words) != 5:
                    raise PackingFileError(path, number, "a box comment is '# box x0 x1 y0 y1'")
                x0, x1, y0, y1 = (_number(w, path, number, "box") for w in words[1:])
                box = (x0, x1, y0, y1)
                if not (x1 > x0 and y1 > y0):
                    raise PackingFileError(path, number, "the box needs x0 < x1 and y0 < y1")
            elif words and words[0].lower() == "units" and len(words) == 2:
                units = words[1]
            continue
        cells = next(csv.reader([text]))
        if header is None:
            header = [c.strip().lower() for c in cells]
            header_line = number
            continue
        if len(cells) != len(header):
            raise PackingFileError(path, number, f"{len(cells)} values, the header names "
                                   f"{len(header)} columns")
        rows.append(cells)
        numbers.append(number)
    if header is None:
        raise PackingFileError(path, None, "empty: a CSV packing has a header x,y,r and rows")
    index = {name: c for c, name in enumerate(header)}
    size = next((s for s in ("r", "radius", "diameter", "d") if s in index), None)
    if "x" not in index or "y" not in index or size is None:
        raise PackingFileError(path, header_line, f"the header {','.join(header)!r} must name "
                               "x, y and r (or radius, diameter)")
    if not rows:
        raise PackingFileError(path, None, "no disks after the header")
    wanted = [index["x"], index["y"], index[size]]
    table = _rows(path, [[r[c].strip() for c in wanted] for r in rows], numbers[0], "CSV",
                  numbers)
    radius = table[:, 2] * (0.5 if size in ("diameter", "d") else 1.0)
    bad = np.flatnonzero(radius <= 0)
    if bad.size:
        raise PackingFileError(path, numbers[bad[0]], f"a {size} <= 0")
    position = np.column_stack([table[:, 0], table[:, 1], np.zeros(len(table))])
    return RawPacking(position=position, radius=radius, box=box, first_line=numbers[0],
                      lines=np.asarray(numbers), units=units)


def _text_lines(path: Path) -> list[str]:
    try:
        with open(path, encoding="utf-8") as f:
            return f.read().splitlines()
    except UnicodeDecodeError as err:
        raise PackingFileError(path, None, f"not a text file ({err.reason} at byte "
                               f"{err.start})") from None
    except OSError as err:
        raise PackingFileError(path, None, f"cannot read it ({err.strerror})") from None


def _at(lines: list[str], k: int, path: Path) -> str:
    if k >= len(lines):
        raise PackingFileError(path, len(lines), "the file ends in the middle of a snapshot")
    return lines[k]


# ------------------------------------------------------------------------------ the packing

def length_scale(units: str, path: Path | str = "") -> float:
    """Metres per length unit of ``units`` (module docstring)."""
    key = units.strip().lower()
    if key == "lj":
        raise ValueError(f"{path}: LAMMPS units lj are dimensionless: rescale the file to a "
                         "length unit and give that as --units")
    if key not in LENGTH_UNITS:
        raise ValueError(f"units {units!r}: one of {', '.join(LENGTH_UNITS)}")
    return LENGTH_UNITS[key]


def read_packing(path: Path, format: str = "auto", units: str | None = None,
                 box: Sequence[float] | None = None, material: Material | None = None,
                 frame: int = -1) -> Packing:
    """The packing in ``path`` (module docstring), in metres.

    format: one of :data:`FORMATS`. units: of the file's lengths (None: the file's own
    statement, else ``si``, metres); an HDF5 file is always in metres. box: the walls
    (x0, x1, y0, y1) in the file's unit, instead of the file's box. material: the particles'
    (None: the reference material, or an HDF5 file's own spec). frame: a dump's snapshot.
    The provenance's ``source`` says what was read and how.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no packing file at {path}")
    if format not in FORMATS:
        raise ValueError(f"--format {format!r}: one of {', '.join(FORMATS)}")
    kind = detect_format(path) if format == "auto" else format
    if kind == "h5":
        if units not in (None, "si", "m"):
            raise ValueError(f"{path}: an HDF5 packing is in metres; --units {units} does not "
                             "apply")
        packing = load_packing(path, material)
        if box is not None:
            packing.walls = _checked_box(np.asarray(box, float), packing.position,
                                         packing.radius, path, None, "--box")
            packing.spec = described_spec(packing.position, packing.radius, packing.walls,
                                          packing.spec.material)
        packing.provenance.setdefault("source", {"format": "h5", "file": str(path)})
        return packing
    if kind == "csv":
        raw = read_csv(path)
    elif kind == "lammps-data":
        raw = read_lammps_data(path)
    else:
        raw = read_lammps_dump(path, frame)
    if units is not None and raw.units is not None and (
            length_scale(units, path) != length_scale(raw.units, path)):
        raise ValueError(f"{path}: the file says its units are {raw.units}, --units says "
                         f"{units}")
    stated = units or raw.units or "si"
    scale = length_scale(stated, path)
    z = raw.position[:, 2]
    xy = raw.position[:, :2] * scale
    radius = raw.radius * scale
    extent = float(np.ptp(xy, axis=0).max()) if len(xy) > 1 else float(radius[0])
    off = np.flatnonzero(np.abs(z - z[0]) * scale > PLANE_TOLERANCE * max(extent, radius.max()))
    if off.size:
        line = None if raw.lines is None else int(raw.lines[off[0]])
        raise PackingFileError(path, line, f"z = {z[off[0]]:g} differs from the first disk's "
                               f"{z[0]:g}: a packing of disks is 2-D (all centres in one plane)")
    if box is not None:
        walls, box_from = np.asarray(box, float) * scale, "--box"
    elif raw.box is not None:
        walls, box_from = np.asarray(raw.box, float) * scale, "file"
    else:
        walls = np.array([np.min(xy[:, 0] - radius), np.max(xy[:, 0] + radius),
                          np.min(xy[:, 1] - radius), np.max(xy[:, 1] + radius)])
        box_from = "the disks' bounding box (no box in the file or --box)"
    walls = _checked_box(walls, xy, radius, path, raw.lines, box_from)
    pairs = overlap_pairs(xy, radius)
    source = {"format": kind, "file": str(path), "units": stated, "metres_per_unit": scale,
              "box_from": box_from, "bounding_box": raw.box is None and box is None,
              "origin_m": [float(walls[0]), float(walls[2])],
              "contacts": "found from the overlaps (d < r_i + r_j)",
              "material": "given" if material is not None else
              "the reference material (docs/method.md §1)", **raw.notes}
    return Packing(position=np.ascontiguousarray(xy), radius=np.ascontiguousarray(radius),
                   walls=walls, pairs=pairs, spec=described_spec(xy, radius, walls, material),
                   provenance={"source": source})


def _checked_box(walls: np.ndarray, xy: np.ndarray, radius: np.ndarray, path: Path,
                 lines: np.ndarray | None, box_from: str) -> np.ndarray:
    if walls.shape != (4,) or not (walls[1] > walls[0] and walls[3] > walls[2]):
        raise ValueError(f"{path}: the box ({box_from}) needs x0 < x1 and y0 < y1, got "
                         f"{walls.tolist()}")
    outside = np.flatnonzero((xy[:, 0] < walls[0]) | (xy[:, 0] > walls[1])
                             | (xy[:, 1] < walls[2]) | (xy[:, 1] > walls[3]))
    if outside.size:
        line = None if lines is None else int(lines[outside[0]])
        raise PackingFileError(path, line, f"the disk centre ({xy[outside[0], 0]:.6g}, "
                               f"{xy[outside[0], 1]:.6g}) m lies outside the box "
                               f"{walls.tolist()} m ({box_from})")
    return walls


def write_csv(packing: Packing, path: Path) -> Path:
    """``packing`` as a CSV of :func:`read_csv` (metres, the box as a comment), every number
    written exactly (17 significant digits), atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.name}.{os.getpid()}.partial")
    w = packing.walls
    with open(partial, "w", encoding="utf-8") as f:
        f.write(f"# grainheat packing, {packing.n} disks\n# units m\n")
        f.write(f"# box {w[0]:.17g} {w[1]:.17g} {w[2]:.17g} {w[3]:.17g}\nx,y,r\n")
        for (x, y), r in zip(packing.position, packing.radius):
            f.write(f"{x:.17g},{y:.17g},{r:.17g}\n")
    os.replace(partial, path)
    return path


# ------------------------------------------------------------------------------ material

MATERIAL_FLAGS = {"density": "--density", "young_modulus": "--young-modulus",
                  "conductivity": "--conductivity", "heat_capacity": "--heat-capacity"}


def material_from(file: Path | None = None, **flags: float | None) -> Material | None:
    """The material a user stated: a TOML or JSON file of :class:`Material` fields, then any
    of ``flags`` (:data:`MATERIAL_FLAGS`) over it; None when nothing was stated."""
    values: dict = {}
    if file is not None:
        file = Path(file)
        try:
            text = file.read_text(encoding="utf-8")
            values = (tomllib.loads(text) if file.suffix.lower() == ".toml" else
                      json.loads(text))
        except OSError as err:
            raise ValueError(f"--material {file}: cannot read it ({err.strerror})") from None
        except ValueError as err:
            raise ValueError(f"--material {file}: not TOML/JSON: {err}") from None
        values = values.get("material", values) if isinstance(values, dict) else values
        if not isinstance(values, dict):
            raise ValueError(f"--material {file}: a table of material fields")
    values.update({k: v for k, v in flags.items() if v is not None})
    if file is None and not values:
        return None
    return from_flags(Material, {**MATERIAL_FLAGS, **{k: f"{k} in --material"
                                                      for k in values
                                                      if k not in MATERIAL_FLAGS}}, **values)


def read_packing_from_flags(path: Path, args) -> Packing:
    """:func:`read_packing` of ``path`` with the flags of
    :func:`.packing_flags.add_packing_flags` (an ``argparse.Namespace``)."""
    material = material_from(args.material, density=args.density,
                             young_modulus=args.young_modulus, conductivity=args.conductivity,
                             heat_capacity=args.heat_capacity) if material_stated(args) else None
    return read_packing(path, args.format, args.units, args.box, material, args.frame)
