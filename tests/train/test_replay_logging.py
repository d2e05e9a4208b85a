"""Training logs carry no TorchRL `Initialized LazyTensorStorage ...` INFO line.

TorchRL logs that line (through its own stdout handler, with ANSI colour codes) when a
`LazyTensorStorage` allocates on its first write; `make train` and self-play logs showed
it. The replay buffer of `builders.make_replay_buffer` keeps it out; TorchRL's warnings
still show, and its INFO lines elsewhere are left alone.
"""

from __future__ import annotations

import logging

import pytest
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from swarm_marl.train import builders, load_run_config
from swarm_marl.train.learner import Learner

TINY = ["agent.collector.num_envs=4", "agent.network.features=32", "agent.network.hidden=[32]"]
LINE = "Initialized LazyTensorStorage"


class Records(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)

    def messages(self) -> list[str]:
        return [record.getMessage() for record in self.records]


@pytest.fixture
def torchrl_records():
    logger = logging.getLogger("torchrl")
    level = logger.level
    logger.setLevel(logging.INFO)  # TorchRL's default (RL_LOGGING_LEVEL), whatever is set
    handler = Records()
    logger.addHandler(handler)
    yield handler
    logger.removeHandler(handler)
    logger.setLevel(level)


def test_plain_lazy_storage_logs_the_line(torchrl_records):
    """The check below can see the line: TorchRL's own storage logs it."""
    config = load_run_config("quick", "td3_small", TINY)
    env = builders.make_env(config.curriculum.stages[0], 2)
    replay = TensorDictReplayBuffer(storage=LazyTensorStorage(100), batch_size=4)
    replay.extend(env.rollout(3, break_when_any_done=False).reshape(-1))
    assert any(LINE in message for message in torchrl_records.messages())


def test_learner_replay_fills_without_the_info_line(torchrl_records, capfd):
    config = load_run_config("quick", "td3_small", TINY)
    env = builders.make_env(config.curriculum.stages[0], 4)
    learner = Learner.build(config, env)
    learner.replay.extend(env.rollout(5, break_when_any_done=False).reshape(-1))
    assert len(learner.replay) == 20
    assert learner.replay.sample().batch_size[0] == builders.online_batch_size(config.agent)
    assert not any(LINE in message for message in torchrl_records.messages())
    captured = capfd.readouterr()
    assert LINE not in captured.out and LINE not in captured.err
    # TorchRL's warnings and later INFO lines still reach its handlers
    logging.getLogger("torchrl").warning("a TorchRL warning")
    logging.getLogger("torchrl").info("a later TorchRL note")
    assert torchrl_records.messages()[-2:] == ["a TorchRL warning", "a later TorchRL note"]


def test_warnings_pass_while_the_storage_allocates(torchrl_records, monkeypatch):
    real_init = LazyTensorStorage._init

    def init_and_warn(self, data):
        logging.getLogger("torchrl").warning("warned while allocating")
        logging.getLogger("torchrl").info("noted while allocating")
        return real_init(self, data)

    monkeypatch.setattr(LazyTensorStorage, "_init", init_and_warn)
    config = load_run_config("quick", "td3_small", TINY)
    env = builders.make_env(config.curriculum.stages[0], 2)
    replay = builders.make_replay_buffer(config.agent)
    replay.extend(env.rollout(3, break_when_any_done=False).reshape(-1))
    messages = torchrl_records.messages()
    assert "warned while allocating" in messages
    assert "noted while allocating" not in messages
    assert not any(LINE in message for message in messages)
