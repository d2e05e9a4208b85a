"""A collector worker that dies (a killed Ray actor, its gloo group) ends the run with one
line saying what happened and how to resume (a checkpoint saved), not a traceback."""

from __future__ import annotations

from swarm_marl.cli import main
from swarm_marl.train import loop as train_loop
from tests.train.test_training import TINY

ActorDiedError = type("ActorDiedError", (Exception,), {"__module__": "ray.exceptions"})


class DyingCollector:
    def __iter__(self):  # a generator, as a collector's: the error comes with a batch
        raise ActorDiedError("The actor died unexpectedly before finishing this task.\nmore")
        yield

    def update_policy_weights_(self, *args, **kwargs):
        pass

    def shutdown(self):
        pass


def test_a_dead_collector_worker_is_one_line_with_the_resume_command(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(train_loop.TrainingRun, "_make_collector", lambda self: DyingCollector())
    run = tmp_path / "run"
    code = main(["train", "quick", "--agent", "td3_small", *TINY, "--run-dir", str(run)])
    out = capsys.readouterr().out
    assert code == 2 and "Traceback" not in out
    line = next(line for line in out.splitlines() if "collector worker died" in line)
    assert "ActorDiedError: The actor died unexpectedly" in line
    assert "swarm-marl train --resume" in " ".join(out.split())
    assert (run / "checkpoint.pt").is_file()  # saved as the worker's death is reported


def test_other_errors_are_not_taken_for_a_worker_death():
    assert train_loop._is_worker_death(ActorDiedError("x"))
    assert train_loop._is_worker_death(RuntimeError("[../gloo/transport/tcp/pair.cc] closed"))
    assert not train_loop._is_worker_death(RuntimeError("size mismatch"))
    assert not train_loop._is_worker_death(ValueError("ActorDiedError"))
