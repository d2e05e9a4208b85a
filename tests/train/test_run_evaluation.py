"""`swarm_marl.train.run_evaluation`: names to commanders and the entries `eval` plays."""

from __future__ import annotations

import pytest

from swarm_marl.config import ConfigError
from swarm_marl.evaluation import RUNS_GROUP
from swarm_marl.sides.baselines import PER_UNIT_CONTROLLERS
from swarm_marl.train.run_evaluation import learner_name, resolve_commander, resolve_entries


def test_baselines_by_name():
    commander, per_unit = resolve_commander("pursuit")
    assert per_unit and commander is PER_UNIT_CONTROLLERS["pursuit"]
    assert resolve_commander("heuristic")[1] is False
    with pytest.raises(ConfigError, match="'nobody' is neither one of heuristic"):
        resolve_commander("nobody")


def test_entries_with_baselines_and_a_shadowed_path(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "random").mkdir()
    notes = []
    entries = resolve_entries(["random", "idle"], baselines=True, on_note=notes.append)
    assert [(e.label, e.group, e.per_unit) for e in entries] == [
        ("random", "random", False),
        ("idle", "idle", True),
        ("heuristic", "heuristic", False),
    ]
    assert notes == ["note: random is the random baseline; write ./random for the path"]
    with pytest.raises(ConfigError, match="RUN 'idle' is given twice"):
        resolve_entries(["idle", "idle"])
    with pytest.raises(ConfigError, match="RUN 'missing': no such file or folder"):
        resolve_entries(["missing"])
    assert RUNS_GROUP == "runs"


def test_learner_names():
    assert learner_name("commander") == "TD3" and learner_name("adversary") == "TD3 attacker"
