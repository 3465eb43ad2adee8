import json
import subprocess
import sys

import pytest
from omegaconf import OmegaConf

from ris_thz.rundir import atomic_path, clean_errors, prepare_run_dir, write_json_atomic, write_text_atomic


def test_atomic_write_replaces_and_keeps_old_file_on_failure(tmp_path):
    target = tmp_path / "results.json"
    write_json_atomic(target, {"a": 1})
    assert json.loads(target.read_text()) == {"a": 1}
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half-written")
            raise RuntimeError("crash mid-write")
    assert json.loads(target.read_text()) == {"a": 1}  # the old file survives
    assert [p.name for p in tmp_path.iterdir()] == ["results.json"]  # no temp litter
    write_text_atomic(target, "new")
    assert target.read_text() == "new"


def test_prepare_run_dir_stores_resolved_config_versions_and_commit(tmp_path):
    cfg = OmegaConf.create({"hop": 2, "scenario": {"num_hops": "${hop}"}})
    out = prepare_run_dir(tmp_path / "run", cfg)
    saved = OmegaConf.load(out / "config.yaml")
    assert saved.scenario.num_hops == 2  # resolved, not "${hop}"
    info = json.loads((out / "run_info.json").read_text())
    assert info["versions"]["torch"] and info["versions"]["ris_thz"]
    assert info["git_commit"] != ""


def test_clean_errors_one_line_exit_code(capsys):
    @clean_errors
    def bad():
        raise ValueError("users: must be >= 1, got 0")

    with pytest.raises(SystemExit) as exc:
        bad()
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.strip() == "error: users: must be >= 1, got 0"


def test_a_forked_sweep_job_returns_its_value_and_a_failed_one_none(tmp_path, monkeypatch):
    """In a multirun every job runs in a forked child (clean_errors): its return value (train's objective, for
    a sweeper) comes back to the launcher; a failed job is recorded in its dir and returns no score."""
    from ris_thz import rundir

    monkeypatch.setattr(rundir, "_hydra_job", lambda: (tmp_path, "job", True))

    @clean_errors
    def good():
        return 0.75

    @clean_errors
    def bad():
        raise ValueError("objective: expected one of ['ratio', 'rate', 'policy_plus_ao'], got 'x'")

    assert good() == 0.75
    assert not (tmp_path / "failed.json").exists()
    assert bad() is None
    assert json.loads((tmp_path / "failed.json").read_text())["exit_code"] == 2
