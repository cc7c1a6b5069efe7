"""A campaign has a step budget (issue 25, case 9): `campaign plan --max-steps` refuses,
before anything is enqueued, RVEs estimated above it (a wall speed of 10⁻¹² m/s ran for
ever), and `campaign run --max-steps` stops a job that would go past it, recorded as the
job's own failure with the reason; both are stated in --help."""
import json

import pytest

from grainheat.clients.cli import build_parser, main

CAMPAIGN = ('name = "budget"\nparticles = 40\nseed = 3\nporosities = [0.14]\n'
            'ratios = [1.0, 0.0]\n[protocol]\nwall_speed = 0.02\n')


def _cli(capsys, *args):
    code = main([*args, "--json"])
    out, err = capsys.readouterr()
    assert "internal error" not in err and "Traceback" not in err, err
    return code, (json.loads(out) if out else None), err


def test_plan_refuses_rves_above_the_budget_and_creates_nothing(tmp_path, capsys):
    (tmp_path / "slow.toml").write_text(CAMPAIGN.replace("0.02", "1e-12"))
    db = tmp_path / "c.db"
    code, out, err = _cli(capsys, "campaign", "plan", "--file", str(tmp_path / "slow.toml"),
                          "--db", str(db))
    assert code == 2 and out is None and not db.exists()
    assert "protocol.wall_speed = 1e-12" in err and "--max-steps" in err


def test_run_stops_a_job_past_the_budget_as_its_own_failure(tmp_path, capsys):
    (tmp_path / "c.toml").write_text(CAMPAIGN)
    db = tmp_path / "c.db"
    assert _cli(capsys, "campaign", "plan", "--file", str(tmp_path / "c.toml"), "--db",
                str(db))[0] == 0
    code, out, _ = _cli(capsys, "campaign", "run", "--db", str(db), "--workers", "1",
                        "--max-attempts", "1", "--max-steps", "5000")
    assert code == 0 and out["counts"]["failed"] == 2 and out["counts"]["done"] == 0
    for failure in out["failures"]:
        assert failure["failure_kind"] == "error" and failure["attempts"] == 1
        assert "StepBudgetError" in failure["error"] and "5000 DEM steps" in failure["error"]
    code, out, _ = _cli(capsys, "campaign", "run", "--db", str(db), "--workers", "1",
                        "--max-attempts", "2")  # the default budget: they finish
    assert code == 0 and out["counts"]["done"] == 2


@pytest.mark.parametrize("argv", [["rve"], ["campaign", "plan"], ["campaign", "run"]])
def test_help_states_the_step_budget(argv, capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args([*argv, "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--max-steps" in text and "step budget" in text and "20,000,000" in text
