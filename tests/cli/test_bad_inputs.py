"""A table of bad inputs through the dispatcher's main (issue 15): each is refused with exit
code 2 and a message naming the field or flag, never an internal error or a traceback, and
before any work (each case runs in well under a second). The first rows are the 17 inputs
that ended in ``internal error`` before."""
from pathlib import Path

import pytest

from grainheat.clients.cli import main

BASE = (Path(__file__).resolve().parents[2] / "clients" / "scenes" /
        "baseline_isotropic.toml").read_text()
TIMES = "times = [500.0, 1000.0, 2000.0, 5000.0]"


def scene(*subs: tuple[str, str], add: str = "") -> str:
    text = BASE
    for old, new in subs:
        assert old in text, old
        text = text.replace(old, new, 1)
    return text + add


CAMPAIGN = 'name = "x"\nporosities = [0.12]\nratios = [1.0]\n'

# (id, argv with {f} for the input file and {d} for the folder, file text or None, expected)
CASES = [
    # the 17 that ended in `internal error`
    ("http url without scheme", ["fvm", "run", "{f}"],
     scene(('provider = "field"', 'provider = "http"\nurl = "not a url"')), "conductivity.url"),
    ("http service not listening", ["fvm", "run", "{f}"],
     scene(('provider = "field"', 'provider = "http"\nurl = "http://127.0.0.1:9"')),
     "conductivity.url"),
    ("tiny fvm dt", ["fvm", "run", "{f}"], scene(("dt = 1.0", "dt = 1e-9")), "--max-steps"),
    ("output time past the end", ["fvm", "run", "{f}"], scene((TIMES, "times = [6000.0]")),
     "output.times[0]"),
    ("4096 x 4096 grid", ["fvm", "run", "{f}"],
     scene(("nx = 80", "nx = 4096"), ("ny = 16", "ny = 4096"), ("end = 5000.0", "end = 2.0"),
           (TIMES, "times = [2.0]")), "--max-cells"),
    ("seed beyond SQLite integers", ["campaign", "plan", "--file", "{f}", "--db", "{d}/c.db"],
     CAMPAIGN + "seed = 9223372036854775807\n", "seed"),
    ("scene is a folder", ["fvm", "run", "{d}"], None, "a folder"),
    ("campaign is a folder", ["campaign", "plan", "--file", "{d}", "--db", "{d}/c.db"], None,
     "a folder"),
    ("rve --out is a file", ["rve", "--particles", "40", "--out", "{f}"], "", "--out"),
    ("export --out is a folder", ["db", "export", "--out", "{d}"], None, "--out"),
    ("plot --out is a file", ["db", "plot", "--out", "{f}"], "", "--out"),
    ("fvm --out is a file", ["fvm", "run", str(Path(__file__).resolve().parents[2] / "clients"
                                               / "scenes" / "baseline_isotropic.toml"),
                             "--out", "{f}"], "", "--out"),
    ("bench dem --packing missing", ["bench", "dem", "--packing", "{d}/nope.csv"], None,
     "--packing"),
    ("bench dem --steps < 1", ["bench", "dem", "--steps", "-5"], None, "--steps"),
    ("bench heat --explicit-window < 0", ["bench", "heat", "--particles", "50",
                                          "--explicit-window", "-1"], None, "--explicit-window"),
    ("uniform-bed --out is a file", ["scene", "uniform-bed", "--particles", "40", "--out",
                                     "{f}"], "", "{f}"),
    ("unreachable --scheduler", ["campaign", "run", "--db", "{d}/c.db", "--scheduler",
                                 "nonsense"], "PLAN", "--scheduler: cannot reach nonsense"),
    # the other rows
    ("status of a missing database", ["campaign", "status", "--db", "{d}/tpyo.sqlite"], None,
     "tpyo.sqlite"),
    ("a system file as the database", ["campaign", "status", "--db", "{f}"],
     "root:x:0:0:root:/root:/bin/bash\n", "not a grainheat database"),
    ("rve of 10 million disks", ["rve", "--particles", "10000000"], None, "--particles"),
    ("campaign of a tiny step", ["campaign", "plan", "--file", "{f}", "--db", "{d}/c.db"],
     'name = "x"\nporosities = {start = 0.10, stop = 0.18, step = 1e-9}\n', "--max-specs"),
    ("campaign of 10 million disks", ["campaign", "plan", "--file", "{f}", "--db", "{d}/c.db"],
     CAMPAIGN + "particles = 10000000\n", "particles"),
    ("output time -10 s", ["fvm", "run", "{f}"], scene((TIMES, "times = [-10.0]")),
     "output.times[0]"),
    ("width 1e-300 m", ["fvm", "run", "{f}"], scene(("lx = 2.5384", "lx = 1e-300")),
     "domain.lx"),
    ("porosity as a string in a scene", ["fvm", "run", "{f}"],
     scene(("porosity = 0.13", 'porosity = "0.12"')), "microstructure.porosity"),
    ("porosity as a boolean in a scene", ["fvm", "run", "{f}"],
     scene(("porosity = 0.13", "porosity = true")), "microstructure.porosity"),
    ("porosity as a string in a campaign", ["campaign", "plan", "--file", "{f}", "--db",
                                            "{d}/c.db"], 'name = "x"\nporosities = ["0.12"]\n',
     "porosities"),
    ("porosity as a boolean in a campaign", ["campaign", "plan", "--file", "{f}", "--db",
                                             "{d}/c.db"], 'name = "x"\nporosities = [true]\n',
     "porosities"),
    ("wall speed as a string", ["campaign", "plan", "--file", "{f}", "--db", "{d}/c.db"],
     CAMPAIGN + '[protocol]\nwall_speed = "0.02"\n', "protocol.wall_speed"),
    ("grid size as a float", ["fvm", "run", "{f}"], scene(("nx = 80", "nx = 80.0")), "grid.nx"),
    # silent wrong answers before
    ("conductivity 1e300", ["fvm", "run", "{f}"],
     scene(("conductivity = 100.0", "conductivity = 1e300")), "material.conductivity"),
    ("dt longer than the run", ["fvm", "run", "{f}"], scene(("dt = 1.0", "dt = 10000.0")),
     "dt"),
    ("end not a whole number of steps", ["fvm", "run", "{f}"], scene(("dt = 1.0", "dt = 3.0")),
     "end"),
    ("output time between steps", ["fvm", "run", "{f}"], scene((TIMES, "times = [2.5]")),
     "output.times[0]"),
    ("probe outside the domain", ["fvm", "run", "{f}"], scene(("y = 0.4", "y = 40.0")),
     "probes[0].y"),
    ("two probes of one name", ["fvm", "run", "{f}"], scene(('name = "B"', 'name = "A"')),
     "probes"),
    ("schedule after the end", ["fvm", "run", "{f}"],
     scene(add="\n[[schedule]]\ntime = 9000.0\nporosity = 0.14\n"), "schedule[0].time"),
    ("fabric f = 5", ["fvm", "run", "{f}"], scene(("fabric = 0.0", "fabric = 5.0")), "fabric"),
    ("ragged sub-region table", ["fvm", "run", "{f}"],
     scene(('kind = "uniform"', 'kind = "subregions"'),
           ("porosity = 0.13", "porosity = [[0.1, 0.2], [0.3]]")), "porosity"),
    ("sub-regions given one number", ["fvm", "run", "{f}"],
     scene(('kind = "uniform"', 'kind = "subregions"')), "porosity"),
    ("grading 1e10", ["fvm", "run", "{f}"], scene(("ny = 16", "ny = 16\ngrading_x = 1e10")),
     "grid.grading_x"),
    ("empty porosity list", ["campaign", "plan", "--file", "{f}", "--db", "{d}/c.db"],
     'name = "x"\nporosities = []\n', "porosities"),
    ("range start above stop", ["campaign", "plan", "--file", "{f}", "--db", "{d}/c.db"],
     'name = "x"\nporosities = {start = 0.18, stop = 0.10, step = 0.01}\n', "stop"),
    ("campaign file not UTF-8", ["campaign", "plan", "--file", "{f}", "--db", "{d}/c.db"],
     b"\xff\xfe\x00", "not a UTF-8 text file"),
    ("worker --nworkers 0", ["worker", "--scheduler", "tcp://127.0.0.1:1", "--nworkers", "0"],
     None, "--nworkers"),
    ("campaign run --lease nan", ["campaign", "run", "--db", "{d}/c.db", "--lease", "nan"],
     "PLAN", "--lease"),
    # issue 25: inputs that ran for ever or ended in `internal error`
    ("campaign wall speed 1e-12", ["campaign", "plan", "--file", "{f}", "--db", "{d}/c.db"],
     CAMPAIGN + "[protocol]\nwall_speed = 1e-12\n", "protocol.wall_speed = 1e-12"),
    ("campaign Young's modulus 1e300", ["campaign", "plan", "--file", "{f}", "--db",
                                        "{d}/c.db"],
     CAMPAIGN + "[material]\nyoung_modulus = 1e300\n", "material.young_modulus = 1e+300"),
    ("paper preset above a step budget", ["campaign", "plan", "--preset", "paper", "--db",
                                          "{d}/c.db", "--max-steps", "1000"], None,
     "--max-steps"),
    ("rve above its step budget", ["rve", "--particles", "40", "--max-steps", "1000"], None,
     "--max-steps"),
    ("rve --max-steps 0", ["rve", "--max-steps", "0"], None, "--max-steps"),
    ("campaign run --max-steps 0", ["campaign", "run", "--db", "{d}/c.db", "--max-steps",
                                    "0"], "PLAN", "--max-steps"),
    ("campaign step 1e-320", ["campaign", "plan", "--file", "{f}", "--db", "{d}/c.db"],
     'name = "x"\nporosities = {start = 0.10, stop = 0.18, step = 1e-320}\n', "--max-specs"),
    ("fvm dt 5e-324", ["fvm", "run", "{f}"], scene(("dt = 1.0", "dt = 5e-324")), "time: dt"),
    ("fvm first step 5e-324 of a tolerance run", ["fvm", "run", "{f}"],
     scene(("dt = 1.0", "dt = 5e-324\ntolerance = 0.01")), "time: dt"),
    ("http url with a broken IPv6 host", ["fvm", "run", "{f}"],
     scene(('provider = "field"', 'provider = "http"\nurl = "http://[::1"')),
     "conductivity.url"),
    ("http url with port 99999", ["fvm", "run", "{f}"],
     scene(('provider = "field"', 'provider = "http"\nurl = "http://127.0.0.1:99999"')),
     "conductivity.url"),
    ("rve seed 2**64", ["rve", "--seed", "18446744073709551616"], None, "--seed"),
    ("rve porosity 1e-300", ["rve", "--porosity", "1e-300"], None, "--porosity"),
    ("scene nested 5e4 deep", ["fvm", "run", "{f}"], "a = " + "[" * 50_000 + "]" * 50_000,
     "nested"),
    ("campaign nested 100 deep", ["campaign", "plan", "--file", "{f}", "--db", "{d}/c.db"],
     'name = "x"\nporosities = ' + "[" * 100 + "0.12" + "]" * 100, "nested"),
]


@pytest.mark.parametrize("name, argv, text, expect", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_refused_with_exit_2_naming_the_field(tmp_path, capsys, name, argv, text,
                                                           expect):
    folder = tmp_path / "d"
    folder.mkdir()
    path = tmp_path / "input.toml"
    if text == "PLAN":  # a small planned database
        (tmp_path / "p.toml").write_text(CAMPAIGN)
        assert main(["campaign", "plan", "--file", str(tmp_path / "p.toml"), "--db",
                     str(folder / "c.db"), "--json"]) == 0
    elif isinstance(text, bytes):
        path.write_bytes(text)
    elif text is not None:
        path.write_text(text)
    capsys.readouterr()
    args = [a.replace("{f}", str(path)).replace("{d}", str(folder)) for a in argv]
    code = main(args if args[0] == "worker" else [*args, "--json"])
    out, err = capsys.readouterr()
    assert code == 2, err
    assert out == "" and "internal error" not in err and "Traceback" not in err
    assert expect.replace("{f}", str(path)) in err, err


@pytest.mark.parametrize("where, text", [
    ("microstructure.porosity", scene(("porosity = 0.13", 'porosity = "' + "x" * 20_000_000
                                       + '"'))),
    ("conductivity.url", scene(('provider = "field"',
                                'provider = "http"\nurl = "' + "x" * 20_000_000 + '"'))),
])
def test_a_20_mb_bad_value_is_named_but_not_echoed_in_full(tmp_path, capsys, where, text):
    path = tmp_path / "big.toml"
    path.write_text(text)
    code = main(["fvm", "run", str(path), "--json"])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and where in err and "internal error" not in err
    assert len(err) < 10_000 and "more characters" in err
