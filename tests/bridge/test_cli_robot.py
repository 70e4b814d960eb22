"""`mpic robot run` (the CLI's thin bridge subcommand)."""

import json

from mpic import cli


def test_dry_run_square_writes_log_and_result(tmp_path, capsys):
    assert cli.main(["robot", "run", "square", "--dry-run", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "ended              completed" in out  # keys padded to the longest, 17
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["ended"] == "completed" and result["steps"] == 800
    assert result["reference_delay_s"] == 0.0  # no guarded approach: the task never waited
    assert result["tracking_rms_m"] < 1e-3
    assert (tmp_path / "log.npz").exists()


def test_host_is_required_without_dry_run(capsys):
    assert cli.main(["robot", "run", "square"]) == 2
    assert "--host ADDRESS is required" in capsys.readouterr().err


def test_unknown_task_is_one_line(capsys):
    assert cli.main(["robot", "run", "squre", "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert "unknown task 'squre'" in err and err.count("\n") == 1


def test_a_scenario_of_another_arm_is_refused_naming_the_key(capsys):
    assert cli.main(["robot", "run", "force-foam-ur5e", "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert "robot.model: the bridge drives a Franka FR3" in err and "'ur5e'" in err
    assert err.count("\n") == 1
