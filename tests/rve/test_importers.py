"""Packings made elsewhere (services/rve/importers.py, docs/formats.md): each format on a small
file the test writes, any origin, units, malformed files (exit 2, the line named), the round
trip through our CSV, ``grainheat homogenize`` and ``validate --packing`` on a shifted CSV."""
import json
import subprocess
import sys

import h5py
import numpy as np
import pytest

from grainheat.clients.cli import main
from grainheat.services.dem.params import Material
from grainheat.services.rve.homogenize import contact_pairs, overlap_pairs
from grainheat.services.rve.importers import (
    PackingFileError,
    detect_format,
    read_packing,
    write_csv,
)
from grainheat.services.rve.packing import (
    FORMAT,
    DescribedSpec,
    Packing,
    described_spec,
    load_packing,
)
from grainheat.services.rve.packing_maps import packing_maps
from grainheat.services.rve.subregions import homogenize_subregions

ORIGIN = (0.444, 0.089)  # the box: walls at x 0.444…, y 0.089…, made by other code
CLI = [sys.executable, "-m", "grainheat.clients.cli"]


def lattice(columns: int = 20, rows: int = 4, r: float = 0.005, origin=(0.0, 0.0),
            seed: int = 1) -> Packing:
    """A jammed square lattice of ``columns × rows`` disks of radius r ± 1 % at spacing
    1.96 r: every neighbour pair and every disk on a wall overlaps (0.98 < 1 − 1 %)."""
    rng = np.random.default_rng(seed)
    s = 2 * r * 0.98
    i, j = np.meshgrid(np.arange(columns), np.arange(rows))
    x = np.column_stack([(i.ravel() + 0.5) * s, (j.ravel() + 0.5) * s]) + np.asarray(origin)
    radius = r * (1 + 0.01 * rng.uniform(-1, 1, columns * rows))
    walls = np.array([origin[0], origin[0] + columns * s, origin[1], origin[1] + rows * s])
    return Packing(x, radius, walls, overlap_pairs(x, radius), described_spec(x, radius, walls))


@pytest.fixture(scope="module")
def shifted():
    return lattice(origin=ORIGIN)


def _data_file(p: Packing, scale: float = 1.0, title_units: str | None = "si",
               style: str = "sphere") -> str:
    """A LAMMPS write_data file of ``p`` (lengths / ``scale``), rows in reverse id order."""
    w = p.walls / scale
    head = ("LAMMPS data file via write_data, version 29Aug2024, timestep = 1000"
            + (f", units = {title_units}" if title_units else "") + "\n\n")
    head += (f"{p.n} atoms\n1 atom types\n\n{w[0]:.17g} {w[1]:.17g} xlo xhi\n"
             f"{w[2]:.17g} {w[3]:.17g} ylo yhi\n-0.5 0.5 zlo zhi\n\nAtoms # {style}\n\n")
    rows = [f"{k + 1} 1 {2 * p.radius[k] / scale:.17g} 2650 {p.position[k, 0] / scale:.17g} "
            f"{p.position[k, 1] / scale:.17g} 0 0 0 0" for k in range(p.n)][::-1]
    vel = [f"{k + 1} 0 0 0 0 0 0" for k in range(p.n)]
    return head + "\n".join(rows) + "\n\nVelocities\n\n" + "\n".join(vel) + "\n"


def _dump(p: Packing, columns: tuple[str, ...], frames: int = 1, units: str | None = None,
          order=None) -> str:
    """A text dump custom of ``p`` with ``columns`` (any order); earlier frames are the
    disks moved by 1 mm (the last frame is ``p``)."""
    w = p.walls
    order = np.arange(p.n) if order is None else order
    out = []
    for f in range(frames):
        shift = 1e-3 * (frames - 1 - f)
        out.append("ITEM: TIMESTEP\n" + str(1000 * f))
        if units:
            out.append(f"ITEM: UNITS\n{units}")
        out.append(f"ITEM: NUMBER OF ATOMS\n{p.n}\nITEM: BOX BOUNDS ff ff pp\n"
                   f"{w[0]:.17g} {w[1]:.17g}\n{w[2]:.17g} {w[3]:.17g}\n-0.5 0.5")
        out.append("ITEM: ATOMS " + " ".join(columns))
        for k in order:
            x, y = p.position[k, 0] + shift, p.position[k, 1]
            value = {"id": k + 1, "type": 1, "x": x, "y": y, "z": 0.0, "radius": p.radius[k],
                     "diameter": 2 * p.radius[k], "xs": (x - w[0]) / (w[1] - w[0]),
                     "ys": (y - w[2]) / (w[3] - w[2]), "zs": 0.5}
            out.append(" ".join(f"{value.get(c, 0.0):.17g}" if c != "id" else str(k + 1)
                                for c in columns))
    return "\n".join(out) + "\n"


LIGGGHTS_COLUMNS = ("id", "type", "type", "x", "y", "z", "ix", "iy", "iz", "vx", "vy", "vz",
                    "fx", "fy", "fz", "omegax", "omegay", "omegaz", "radius")


def _same(a: Packing, b: Packing, rtol: float = 0.0) -> None:
    np.testing.assert_allclose(a.position, b.position, rtol=rtol, atol=0)
    np.testing.assert_allclose(a.radius, b.radius, rtol=rtol, atol=0)
    np.testing.assert_allclose(a.walls, b.walls, rtol=rtol, atol=0)
    np.testing.assert_array_equal(a.pairs, b.pairs)


# ------------------------------------------------------------------------------ formats

def test_overlap_pairs_are_the_brute_force_overlapping_pairs(rng):
    x = rng.uniform(0, 0.1, (300, 2))
    r = rng.uniform(0.002, 0.006, 300)
    i, j = np.triu_indices(300, 1)
    brute = contact_pairs(x, r, np.column_stack([i, j]))
    np.testing.assert_array_equal(overlap_pairs(x, r), brute)


def test_lammps_data_file_of_a_shifted_box(tmp_path, shifted):
    path = tmp_path / "packing.data"
    path.write_text(_data_file(shifted))
    assert detect_format(path) == "lammps-data"
    got = read_packing(path)
    _same(got, shifted)  # exact: 17 digits written; rows sorted back by id
    assert got.origin == ORIGIN
    assert got.provenance["source"]["units"] == "si"  # from write_data's title
    assert isinstance(got.spec, DescribedSpec) and got.spec.material == Material()


@pytest.mark.parametrize("units, scale", [("cgs", 1e-2), ("micro", 1e-6), ("mm", 1e-3)])
def test_units_are_converted_to_metres(tmp_path, shifted, units, scale):
    path = tmp_path / "packing.data"
    path.write_text(_data_file(shifted, scale, title_units=None))
    got = read_packing(path, units=units)
    _same(got, shifted, rtol=1e-14)
    assert got.provenance["source"]["metres_per_unit"] == scale


def test_the_units_a_file_states_are_used_and_a_contradiction_refused(tmp_path, shifted):
    path = tmp_path / "packing.data"
    path.write_text(_data_file(shifted, 1e-2, title_units="cgs"))
    _same(read_packing(path), shifted, rtol=1e-14)
    with pytest.raises(ValueError, match="units are cgs, --units says si"):
        read_packing(path, units="si")
    with pytest.raises(ValueError, match="lj are dimensionless"):
        read_packing(path, units="lj")


@pytest.mark.parametrize("columns", [
    ("id", "type", "x", "y", "z", "radius"),
    ("radius", "z", "y", "type", "x", "id", "vx"),  # any column order
    ("id", "type", "xs", "ys", "zs", "diameter"),  # scaled coordinates, diameters
    ("id", "x", "y", "radius"),  # a 2-D dump without z
])
def test_lammps_dump_any_columns(tmp_path, shifted, columns):
    path = tmp_path / "packing.dump"
    order = np.random.default_rng(3).permutation(shifted.n)  # ids out of order
    path.write_text(_dump(shifted, columns, order=order))
    assert detect_format(path) == "lammps-dump"
    got = read_packing(path, format="lammps-dump")
    scaled = "xs" in columns
    _same(got, shifted, rtol=1e-14 if scaled else 0.0)


def test_liggghts_dump_last_frame_by_default_and_any_frame(tmp_path, shifted):
    path = tmp_path / "post.liggghts"
    path.write_text(_dump(shifted, LIGGGHTS_COLUMNS, frames=3, units="si"))
    got = read_packing(path, format="liggghts")
    _same(got, shifted)
    assert got.provenance["source"]["frame"] == 2 and got.provenance["source"]["frames"] == 3
    first = read_packing(path, format="liggghts", frame=0)
    np.testing.assert_allclose(first.position[:, 0], shifted.position[:, 0] + 2e-3)


def test_csv_with_a_box_comment_and_units(tmp_path, shifted):
    path = tmp_path / "p.csv"
    lines = ["# made elsewhere", "# units mm",
             "# box " + " ".join(f"{v * 1e3:.17g}" for v in shifted.walls), "id,x,y,diameter"]
    lines += [f"{k},{x * 1e3:.17g},{y * 1e3:.17g},{2e3 * r:.17g}"
              for k, ((x, y), r) in enumerate(zip(shifted.position, shifted.radius))]
    path.write_text("\n".join(lines) + "\n")
    _same(read_packing(path), shifted, rtol=1e-14)


def test_csv_without_a_box_takes_the_flag_or_the_bounding_box(tmp_path, shifted):
    path = tmp_path / "p.csv"
    path.write_text("x,y,r\n" + "".join(f"{x:.17g},{y:.17g},{r:.17g}\n" for (x, y), r in
                                        zip(shifted.position, shifted.radius)))
    _same(read_packing(path, box=shifted.walls), shifted)
    tight = read_packing(path).walls
    x, r = shifted.position, shifted.radius
    np.testing.assert_allclose(tight, [np.min(x[:, 0] - r), np.max(x[:, 0] + r),
                                       np.min(x[:, 1] - r), np.max(x[:, 1] + r)])


def test_round_trip_through_our_csv_gives_the_same_homogenization(tmp_path, shifted):
    again = read_packing(write_csv(shifted, tmp_path / "p.csv"))
    _same(again, shifted)
    a, b = packing_maps(shifted, 5, 2), packing_maps(again, 5, 2)
    for name in ("porosity", "fabric", "conductivity", "contacts"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_an_hdf5_packing_without_spec_provenance_or_contacts(tmp_path, shifted):
    """What other code writes in our layout: only the format, positions, radii and walls."""
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f.attrs["format"] = FORMAT
        for name in ("position", "radius", "walls"):
            f[name] = getattr(shifted, name)
    got = load_packing(path)
    _same(got, shifted)
    assert isinstance(got.spec, DescribedSpec) and got.spec.width == pytest.approx(
        shifted.walls[1] - shifted.walls[0])
    hot = Material(conductivity=26.0)
    assert read_packing(path, material=hot).spec.material == hot


def test_a_described_spec_names_the_packing_not_only_its_box(shifted):
    other = lattice(origin=ORIGIN, seed=2)  # same box, other radii
    assert shifted.spec.key() != other.spec.key()
    assert shifted.spec.key() == described_spec(shifted.position, shifted.radius,
                                                shifted.walls).key()


# ------------------------------------------------------------------------------ bad files

def _row(text: str, line: int, change) -> str:
    """``text`` with its line ``line`` (1-based) replaced by ``change(line_text)``."""
    rows = text.split("\n")
    rows[line - 1] = change(rows[line - 1])
    return "\n".join(rows)


DUMP = ("id", "type", "x", "y", "z", "radius")
MALFORMED = [  # (name, file suffix, text from the shifted lattice, line named, words)
    ("dump row with a value missing", "dump",
     lambda p: _row(_dump(p, DUMP), 12, lambda t: t.rsplit(" ", 1)[0]), 12, "5 values"),
    ("dump row with a word", "dump",
     lambda p: _row(_dump(p, DUMP), 12, lambda t: t.replace(t.split()[2], "1.0e-3x")), 12,
     "not a number"),  # in the x column (a word in a column not read is let through)
    ("dump cut short", "dump", lambda p: "\n".join(_dump(p, DUMP).split("\n")[:20]), 20,
     "ends after"),
    ("dump without radius", "dump", lambda p: _dump(p, ("id", "type", "x", "y", "z")), 9,
     "no radius or diameter"),
    ("data file atom_style atomic", "data", lambda p: _data_file(p, style="atomic"), 10,
     "atom_style"),
    ("data file short of atoms", "data",
     lambda p: _data_file(p).replace("80 atoms", "81 atoms"), 3, "81 atoms"),
    ("data file with a non-number", "data",
     lambda p: _row(_data_file(p), 12, lambda t: t.replace(" 1 ", " x ", 1)), 12,
     "not a number"),
    ("data file with a z off the plane", "data",
     lambda p: _row(_data_file(p), 12, lambda t: t.replace(" 0 0 0 0", " 0.25 0 0 0")), 12,
     "2-D"),
    ("csv without r", "csv", lambda p: "x,y\n1,2\n", 1, "must name"),
    ("csv with a disk outside its box", "csv",
     lambda p: "# box 0 1 0 1\nx,y,r\n0.5,0.5,0.1\n2,0.5,0.1\n", 4, "outside the box"),
    ("csv with a negative radius", "csv", lambda p: "x,y,r\n0.5,0.5,0.1\n0.7,0.5,-0.1\n", 3,
     "<= 0"),
]


@pytest.mark.parametrize("name, suffix, text, line, words", MALFORMED,
                         ids=[m[0] for m in MALFORMED])
def test_a_malformed_file_is_exit_2_with_the_file_and_line(tmp_path, capsys, shifted, name,
                                                           suffix, text, line, words):
    path = tmp_path / f"bad.{suffix}"
    path.write_text(text(shifted))
    assert main(["homogenize", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    assert f"{path}, line {line}:" in err and words in err, err


def test_read_errors_are_packing_file_errors(tmp_path):
    path = tmp_path / "x.dump"
    path.write_text("ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\n")
    with pytest.raises(PackingFileError, match="no ITEM: ATOMS"):
        read_packing(path)


# ------------------------------------------------------------------------------ commands

def test_homogenize_command_json_and_files(tmp_path, capsys, shifted):
    path = write_csv(shifted, tmp_path / "p.csv")
    out = tmp_path / "maps"
    assert main(["homogenize", str(path), "--grid", "5", "2", "--young-modulus", "6e8",
                 "--conductivity", "26", "--out", str(out), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    maps = homogenize_subregions(shifted.position, shifted.radius, shifted.pairs,
                                 tuple(shifted.walls), 2, 5, young_modulus=6e8)
    np.testing.assert_array_equal(r["porosity"], maps.porosity)
    np.testing.assert_allclose(r["k_w_per_m_k"]["kyy"], 26 * maps.conductivity[..., 1],
                               rtol=1e-15)
    np.testing.assert_array_equal(r["stress_pa"]["syy"], maps.stress[..., 1])
    assert r["packing"]["origin_m"] == list(ORIGIN) and r["grid"]["nx"] == 5
    assert r["material"]["conductivity"] == 26 and r["material"]["source"].startswith("given")
    data = np.load(out / "subregions.npz")
    assert data["porosity"].shape == (2, 5) and data["fabric"].shape == (2, 5, 3)
    # the FVM reads them: the scene written beside them runs
    done = subprocess.run([*CLI, "fvm", "run", str(out / "scene.toml"), "--json"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert json.loads(done.stdout)["cells"] == 10


def test_homogenize_human_table_and_no_stress_without_a_material(tmp_path, capsys, shifted):
    path = write_csv(shifted, tmp_path / "p.csv")
    assert main(["homogenize", str(path)]) == 0
    text = capsys.readouterr().out
    assert "grid 10 × 2" in text and "not computed" in text
    assert len(text.splitlines()) == 4 + 20 + 2  # header lines, 20 rectangles, means, stress


def test_the_scene_is_the_same_in_the_box_frame_wherever_the_box_is():
    """The validation scene's DEM side on a packing whose box starts at ORIGIN and on the same
    packing at the origin: the same grid, probes (relative to the box), maps and heat."""
    from grainheat.clients.scenes.validation.scene import ValidationSettings, dem_reference

    at_zero = lattice()
    moved = Packing(at_zero.position + ORIGIN, at_zero.radius,
                    at_zero.walls + np.repeat(ORIGIN, 2), at_zero.pairs, at_zero.spec)
    settings = ValidationSettings(checks=False)
    a, b = dem_reference(at_zero, settings), dem_reference(moved, settings)
    for name in ("A", "B"):
        np.testing.assert_allclose(a.probes[name], b.probes[name], rtol=1e-12)
    for name in ("porosity", "conductivity", "contacts"):
        np.testing.assert_allclose(getattr(a.maps, name), getattr(b.maps, name), rtol=1e-9)
    assert [w.tolist() for w in a.windows] == [w.tolist() for w in b.windows]
    np.testing.assert_allclose(a.heat.mean, b.heat.mean, rtol=1e-9, atol=1e-9)


def test_validate_on_a_shifted_csv_packing(tmp_path, shifted):
    path = write_csv(shifted, tmp_path / "shifted.csv")
    done = subprocess.run([*CLI, "validate", "--packing", str(path), "--json"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    r = json.loads(done.stdout)
    assert r["packing"]["particles"] == shifted.n
    assert r["packing"]["provenance"]["shifted_by_m"] == list(ORIGIN)
    assert r["packing"]["provenance"]["source"]["format"] == "csv"
    w, h = shifted.walls[1] - shifted.walls[0], shifted.walls[3] - shifted.walls[2]
    assert r["probes_m"]["A"] == pytest.approx([w / 2, 0.4 / 0.5077 * h])  # in the box frame
    assert all(np.isfinite(r["errors_percent"]["without_ml"][k]) for k in ("A", "B", "mean"))


def test_the_examples_of_docs_formats_read(tmp_path):
    """docs/formats.md's LAMMPS data, dump and CSV examples are files the readers take."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "formats.md").read_text()
    blocks = re.findall(r"```\n(.*?)```", text, re.S)[:3]
    got = []
    for block, suffix in zip(blocks, ("data", "dump", "csv")):
        path = tmp_path / f"example.{suffix}"
        path.write_text(block)
        got.append(read_packing(path))
    for p in got:
        assert p.walls.tolist() == pytest.approx([0.444, 2.983, 0.089, 0.597])
        assert p.position[0].tolist() == pytest.approx([0.449, 0.094])
    assert got[0].radius.tolist() == pytest.approx(got[1].radius.tolist())
    assert got[2].provenance["source"]["units"] == "mm"


def test_validate_refuses_walls_that_only_touch_the_disks(tmp_path, capsys, shifted):
    """A CSV without a box gets the disks' bounding box: no disk overlaps the heated bottom
    wall, so no heat would enter; refused (exit 2) before the scene runs."""
    path = tmp_path / "nobox.csv"
    path.write_text("x,y,r\n" + "".join(f"{x:.17g},{y:.17g},{r:.17g}\n" for (x, y), r in
                                        zip(shifted.position, shifted.radius)))
    assert main(["validate", "--packing", str(path)]) == 2
    assert "no disk overlaps the bottom wall" in capsys.readouterr().err


def test_material_from_a_file_and_flags_over_it(tmp_path, capsys, shifted):
    path = write_csv(shifted, tmp_path / "p.csv")
    material = tmp_path / "glass.toml"
    material.write_text("[material]\nconductivity = 1.1\nheat_capacity = 840.0\n")
    assert main(["homogenize", str(path), "--material", str(material), "--heat-capacity",
                 "800", "--json"]) == 0
    m = json.loads(capsys.readouterr().out)["material"]
    assert (m["conductivity"], m["heat_capacity"], m["density"]) == (1.1, 800.0, 2650.0)
    material.write_text("conductivty = 1.1\n")
    assert main(["homogenize", str(path), "--material", str(material)]) == 2
    assert "conductivty" in capsys.readouterr().err


@pytest.mark.parametrize("comment", ["# units: mm", "# units = mm", "# units mm"])
def test_a_units_comment_in_any_usual_form_converts(tmp_path, comment):
    path = tmp_path / "p.csv"
    path.write_text(f"{comment}\nx,y,r\n1,2,0.5\n4,2,0.5\n")
    packing = read_packing(path)
    np.testing.assert_allclose(packing.radius, [5e-4, 5e-4])


@pytest.mark.parametrize("comment", ["# units:", "# box: 0 1 0", "# units = mm cm"])
def test_a_units_or_box_comment_that_does_not_parse_is_refused_by_line(tmp_path, comment):
    path = tmp_path / "p.csv"
    path.write_text(f"x,y,r\n{comment}\n1,2,0.5\n")
    with pytest.raises(PackingFileError, match="line 2"):
        read_packing(path)


@pytest.mark.skipif(__import__("shutil").which("lmp") is None,
                    reason="LAMMPS (lmp) is not installed")
def test_a_packing_lammps_itself_writes_is_read_with_its_walls(tmp_path):
    """The peer recipe (benchmarks/peers/dem/lammps/in.validation_box) run by LAMMPS on 30
    disks: its write_dump (ITEM: UNITS first, extra columns, 12 digits) is read in metres, the
    box is the walls (change_box onto them), every wall carries disks, and the box porosity
    is the one the box was sized for."""
    from pathlib import Path

    peer = Path(__file__).resolve().parents[2] / "benchmarks" / "peers" / "dem"
    sys.path.insert(0, str(peer))
    try:
        from gen_validation_box import BOX_POROSITY, generate
    finally:
        sys.path.remove(str(peer))
    scene = generate(30, 1, tmp_path, relax_steps=6000)
    done = subprocess.run(["lmp", "-in", str(peer / "lammps" / "in.validation_box"), "-log",
                           "none"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and "DUMPED" in done.stdout, done.stdout[-2000:]
    packing = read_packing(tmp_path / "packing.dump")
    source = packing.provenance["source"]
    assert (source["format"], source["units"], packing.n) == ("lammps-dump", "si", 30)
    np.testing.assert_allclose(packing.walls, [0.0, scene["width_m"], 0.0, scene["height_m"]],
                               rtol=0, atol=1e-9)
    assert packing.box_porosity() == pytest.approx(BOX_POROSITY, abs=1e-9)
    x, r, w = packing.position, packing.radius, packing.walls
    gaps = np.column_stack([x[:, 0] - w[0], w[1] - x[:, 0], x[:, 1] - w[2], w[3] - x[:, 1]])
    assert (gaps > 0).all() and (gaps < r[:, None]).any(axis=0).all()  # every wall pressed
    assert len(packing.pairs) > 30
