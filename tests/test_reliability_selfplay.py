"""A self-play run folder edited by hand: one clear line on resume, or the work done again.

A hand-edited `payoff.csv` (NaN in a row, an extra column, a duplicate row, a bad header)
and a garbage `selfplay_state.json` are one line naming the file (and the line) and what
to do; a payoff row deleted together with its job file under `jobs/payoff/` is played
again. No training runs here: payoff jobs go to a stand-in executor.
"""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from swarm_marl.cli import main
from swarm_marl.selfplay import jobs
from swarm_marl.selfplay.config import load_selfplay_config
from swarm_marl.selfplay.loop import SelfPlayRun
from swarm_marl.selfplay.payoff import PayoffEntry, PayoffTable
from swarm_marl.selfplay.state import STATE_FILE, write_header

ROW_REMEDY = "fix or delete that line (a missing row is filled in again on the next run)"


def _fake_payoff(calls: list[str]):
    """An executor for payoff jobs: a fixed entry per pair, written as the real one is."""

    def run(job: jobs.Job) -> Path:
        assert job.kind == "payoff", job.name
        calls.append(job.name)
        inputs = job.inputs
        entry = PayoffEntry.from_episodes(
            inputs["commander"], inputs["adversary"], [1.0, 2.0, 4.0], [0.5] * 3, [0.25] * 3
        )
        return jobs.write_entry(job.output, entry, [1.0, 2.0, 4.0])

    return run


@pytest.fixture
def config():
    return load_selfplay_config("selfplay_smoke")


@pytest.fixture
def run_folder(tmp_path, config) -> Path:
    """A run folder after generation 0's payoff entries (config, state, table, job files)."""
    folder = tmp_path / "run"
    run = SelfPlayRun(config, folder, executor=_fake_payoff([]))
    try:
        write_header(run.run_dir, config)
        run.state.save()
        run.update_empirical_gamestate(0)
    finally:
        run.close()
    assert len(PayoffTable.load(folder)) == 2
    return folder


def _rows(folder: Path) -> list[list[str]]:
    return list(csv.reader((folder / "payoff.csv").read_text().splitlines()))


def _write_rows(folder: Path, rows: list[list[str]]) -> None:
    (folder / "payoff.csv").write_text("".join(",".join(row) + "\n" for row in rows))


def _resume_line(folder: Path, capsys) -> tuple[int, str]:
    code = main(["selfplay", "--resume", str(folder)])
    out = capsys.readouterr().out
    assert out.startswith("self-play run folder:") and "Traceback" not in out
    last = out.strip().splitlines()[-1]  # the folder line may wrap; the error line does not
    assert out.count(last.partition(":")[0] + ":") == 1
    return code, last


def _nan_in_a_middle_row(rows):
    rows[1][3] = "nan"
    return rows


def _extra_column(rows):
    rows[1].append("7")
    return rows


def _duplicate_row(rows):
    return [rows[0], rows[1], rows[1], *rows[2:]]


@pytest.mark.parametrize(
    ("edit", "line", "problem"),
    [
        (_nan_in_a_middle_row, 2, "mean_return must be finite, got nan"),
        (_extra_column, 2, "expected 9 fields, got 10"),
        (
            _duplicate_row,
            3,
            "pair ('commander/g000', 'scripted:direct') appears twice (tables combine with "
            "PayoffTable.merge, not by concatenating files)",
        ),
    ],
)
def test_a_hand_edited_payoff_row_is_one_line_naming_file_and_line(
    run_folder, capsys, edit, line, problem
):
    _write_rows(run_folder, edit(_rows(run_folder)))
    code, message = _resume_line(run_folder, capsys)
    assert code == 2
    path = run_folder.resolve() / "payoff.csv"
    assert message == f"payoff table error: {path}, line {line}: {problem}; {ROW_REMEDY}"


def test_a_bad_payoff_header_is_one_line(run_folder, capsys):
    rows = _rows(run_folder)
    _write_rows(run_folder, [["commander", "adversary", "episodes", "mean"], *rows[1:]])
    code, message = _resume_line(run_folder, capsys)
    assert code == 2
    assert message.startswith(f"payoff table error: {run_folder.resolve() / 'payoff.csv'}, line 1")
    assert message.endswith(
        "fix the header or delete the file (its rows are filled in again on the next run)"
    )


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("{garbage", "invalid JSON at line 1, column 2"),
        (b"\xff\xfe\x00", "not UTF-8 text"),
        ('{"format": "swarm_marl.selfplay_state.v1", "completed": []}', "`completed` is not"),
        ("[1, 2]", "no format 'swarm_marl.selfplay_state.v1'"),
    ],
)
def test_a_garbage_state_file_is_one_line_naming_it(run_folder, capsys, text, problem):
    path = run_folder / STATE_FILE
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    code, message = _resume_line(run_folder, capsys)
    assert code == 2
    assert message.startswith(f"run state error: {path}: not a self-play state file (")
    assert problem in message


def _without(folder: Path, pair: tuple[str, str]) -> None:
    """Delete `pair`'s row of payoff.csv."""
    rows = _rows(folder)
    _write_rows(folder, [row for row in rows if tuple(row[:2]) != pair])


def test_a_deleted_row_is_read_back_from_its_job_file(run_folder, config):
    before = PayoffTable.load(run_folder).to_records()
    _without(run_folder, ("commander/g000", "scripted:spread"))
    calls: list[str] = []
    run = SelfPlayRun(config, run_folder, resume=True, executor=_fake_payoff(calls))
    try:
        run.update_empirical_gamestate(0)
    finally:
        run.close()
    assert calls == []  # nothing played: the job file still holds the entry
    assert sorted(map(str, PayoffTable.load(run_folder).to_records())) == sorted(map(str, before))


def test_a_row_deleted_with_its_job_file_is_played_again(run_folder, config):
    before = PayoffTable.load(run_folder).to_records()
    pair = ("commander/g000", "scripted:spread")
    _without(run_folder, pair)
    job_file = run_folder / "jobs" / "payoff" / "commander_g000__scripted_spread.json"
    assert job_file.is_file()
    job_file.unlink()
    calls: list[str] = []
    run = SelfPlayRun(config, run_folder, resume=True, executor=_fake_payoff(calls))
    try:
        run.update_empirical_gamestate(0)
    finally:
        run.close()
    assert calls == ["payoff/commander/g000|scripted:spread"]
    assert job_file.is_file()
    assert sorted(map(str, PayoffTable.load(run_folder).to_records())) == sorted(map(str, before))


def test_a_damaged_payoff_job_file_is_played_again_when_its_row_is_gone(run_folder, config):
    before = PayoffTable.load(run_folder).to_records()
    pair = ("commander/g000", "scripted:spread")
    _without(run_folder, pair)
    job_file = run_folder / "jobs" / "payoff" / "commander_g000__scripted_spread.json"
    job_file.write_text('{"commander": "commander/g000", "episodes"')  # torn JSON
    calls: list[str] = []
    run = SelfPlayRun(config, run_folder, resume=True, executor=_fake_payoff(calls))
    try:
        run.update_empirical_gamestate(0)
    finally:
        run.close()
    assert calls == ["payoff/commander/g000|scripted:spread"]
    assert jobs.read_entry(job_file).commander == "commander/g000"
    assert sorted(map(str, PayoffTable.load(run_folder).to_records())) == sorted(map(str, before))


def test_a_damaged_job_file_beside_its_row_leaves_the_bounds_to_the_row(run_folder, config):
    job_file = run_folder / "jobs" / "payoff" / "commander_g000__scripted_spread.json"
    job_file.write_text("{garbage")
    run = SelfPlayRun(config, run_folder, resume=True, executor=_fake_payoff([]))
    try:
        run.update_meta_strategies(0)
        run.update_exploitability(0)  # the row's mean and std stand in for its episodes
    finally:
        run.close()
    assert (run_folder / "exploitability.csv").is_file()


def test_a_damaged_meta_record_is_one_line_naming_it(run_folder, config):
    from swarm_marl.selfplay.state import RunStateError  # the error under test

    run = SelfPlayRun(config, run_folder, resume=True, executor=_fake_payoff([]))
    try:
        run.update_meta_strategies(0)
        path = run_folder / "meta" / "g000.json"
        path.write_text("{not json")
        with pytest.raises(RunStateError, match=r"g000\.json: not a meta-game record") as info:
            run.meta(0)
        assert "\n" not in str(info.value) and "g000/meta" in str(info.value)
    finally:
        run.close()


def test_sigterm_outside_training_prints_how_to_resume_and_exits_143(run_folder, config):
    import os
    import signal

    from rich.console import Console  # the run's console, recorded

    def terminated_job(job: jobs.Job) -> Path:
        os.kill(os.getpid(), signal.SIGTERM)  # e.g. `docker stop` during a payoff entry
        raise AssertionError("SIGTERM did not stop the job")

    console = Console(record=True, width=300)
    run = SelfPlayRun(config, run_folder, resume=True, console=console, executor=terminated_job)
    before = signal.getsignal(signal.SIGTERM)
    try:
        assert run.run() == 143
    finally:
        run.close()
    text = console.export_text()
    assert "interrupted during the current job" in text and "--resume" in text
    assert signal.getsignal(signal.SIGTERM) == before  # the handler is put back
    assert len(PayoffTable.load(run_folder)) == 2  # what was recorded stays
