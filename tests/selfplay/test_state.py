"""The run folder's bookkeeping without any training: lock, state file, names and places."""

from __future__ import annotations

import json
import typing

import pytest

from swarm_marl.config import ConfigError
from swarm_marl.selfplay.config import SelfPlayConfig
from swarm_marl.selfplay.jobs import payoff_job
from swarm_marl.selfplay.lock import RunLock
from swarm_marl.selfplay.paths import RunPaths, entry_stem, other_role, policy_name, pool_member
from swarm_marl.selfplay.solvers import META_SOLVERS, SOLVER_NAMES, TRAINING_TARGETS
from swarm_marl.selfplay.state import STATE_FILE, STATE_FORMAT, RunState, check_resume


def test_a_second_lock_on_the_same_folder_is_refused_until_the_first_closes(tmp_path):
    first = RunLock(tmp_path)
    with pytest.raises(ConfigError, match="is in use by another self-play run"):
        RunLock(tmp_path)
    first.close()
    RunLock(tmp_path).close()


def test_resume_needs_a_state_file_and_a_fresh_run_needs_none(tmp_path):
    with pytest.raises(ConfigError, match=rf"cannot resume .*: it holds no {STATE_FILE}"):
        check_resume(tmp_path, resume=True)
    check_resume(tmp_path, resume=False)
    RunState(tmp_path, resume=False).save()
    with pytest.raises(ConfigError, match=r"already holds a self-play run.*--resume"):
        check_resume(tmp_path, resume=False)
    check_resume(tmp_path, resume=True)


def test_a_state_file_of_another_format_is_refused(tmp_path):
    (tmp_path / STATE_FILE).write_text(json.dumps({"format": "other", "completed": {}}))
    with pytest.raises(ConfigError, match="not a self-play state file"):
        RunState(tmp_path, resume=True)


def test_recorded_jobs_do_not_depend_on_where_the_folder_lies(tmp_path):
    def job(root, episodes=2):
        return payoff_job(
            "payoff/commander/g000|scripted:direct",
            commander="commander/g000",
            adversary="scripted:direct",
            commander_spec=f"policy:{root}/pool/commander/g000.pt",
            adversary_spec="scripted:direct",
            scenario="paper_s1",
            overrides=[],
            episodes=episodes,
            seed=0,
            output=root / "jobs" / "payoff" / "entry.json",
        )

    first, moved = tmp_path / "first", tmp_path / "moved"
    first.mkdir()
    state = RunState(first, resume=False)
    assert not state.done(job(first).name) and not state.recorded(job(first))
    state.record(job(first).name, job(first).to_dict())
    saved = json.loads((first / STATE_FILE).read_text())
    assert saved["format"] == STATE_FORMAT
    assert str(first) not in json.dumps(saved) and "<run>" in json.dumps(saved)

    moved.mkdir()
    (first / STATE_FILE).rename(moved / STATE_FILE)
    resumed = RunState(moved, resume=True)
    assert resumed.done(job(moved).name) and resumed.recorded(job(moved))
    with pytest.raises(ConfigError, match="differs from the one this config plans"):
        resumed.recorded(job(moved, episodes=3))


def test_names_and_places_of_a_run_folder(tmp_path):
    paths = RunPaths(tmp_path)
    assert policy_name("adversary", 3) == "adversary/g003"
    assert other_role("commander") == "adversary" and other_role("adversary") == "commander"
    assert pool_member("commander/g012") == "g012.pt"
    assert paths.snapshot_path("commander", 2) == tmp_path / "pool" / "commander" / "g002.pt"
    assert paths.br_run_dir("adversary", 1) == tmp_path / "runs" / "g001-adversary"
    assert paths.meta_path(0) == tmp_path / "meta" / "g000.json"
    assert entry_stem("commander/g000", "scripted:direct") == "commander_g000__scripted_direct"
    assert paths.entry_path("commander/g000", "scripted:direct") == (
        tmp_path / "jobs" / "payoff" / "commander_g000__scripted_direct.json"
    )
    assert paths.spec("scripted:waves") == "scripted:waves"
    assert paths.spec("adversary/g001") == f"policy:{tmp_path / 'pool/adversary/g001.pt'}"


def test_the_solver_and_schedule_tables_are_the_config_choices():
    hints = typing.get_type_hints(SelfPlayConfig)
    assert set(typing.get_args(hints["meta_solver"])) == set(META_SOLVERS) == set(SOLVER_NAMES)
    assert set(typing.get_args(hints["schedule"])) == set(TRAINING_TARGETS)
    assert [TRAINING_TARGETS["alternate"](g) for g in (1, 2, 3)] == [
        ["adversary"],
        ["commander"],
        ["adversary"],
    ]
    assert TRAINING_TARGETS["both"](5) == ["commander", "adversary"]
