"""The BenchMARL task of docs/other_libraries.md (`tests/integration/benchmarl_task.py`).

* The page shows that module's code as it is.
* Its spec methods keep BenchMARL's contract (read from BenchMARL 1.5.1's
  `Experiment._setup_task`, `Algorithm._check_specs` and MADDPG's spec use): specs of one
  environment, without the env batch dimension; one `(group, "action")` per group; one
  `(group, "info")` per group. This runs without BenchMARL: where it is not installed, the
  task module is loaded over a stand-in for `benchmarl.environments.common`.
* `@slow`: a tiny MADDPG `Experiment` (CPU, 160 frames) trains on the task and logs each
  group's return; skipped where BenchMARL is not installed (as in the project's venv).
  Run by hand in a separate venv: `pip install -c constraints.txt -e . benchmarl`
  (BenchMARL 1.5.1, the newest release pip accepts beside torchrl 0.15).
"""

from __future__ import annotations

import enum
import importlib.util
import re
import sys
import types
from pathlib import Path

import pytest
import torch
import torchrl.collectors
from torchrl.data import Composite, Unbounded
from torchrl.envs import Compose, TransformedEnv

ROOT = Path(__file__).resolve().parents[2]
TASK_FILE = Path(__file__).with_name("benchmarl_task.py")
MARKER = "# --- docs/other_libraries.md: BenchMARL task ---\n"
GROUPS = {"commander": ["commander_0"], "adversary": ["adversary_0"]}


def _documented_code() -> str:
    return TASK_FILE.read_text().split(MARKER, 1)[1]


def _benchmarl_installed() -> bool:
    return importlib.util.find_spec("benchmarl") is not None


def _alias_sync_data_collector(monkeypatch: pytest.MonkeyPatch) -> None:
    """BenchMARL 1.5.1 imports `torchrl.collectors.SyncDataCollector`, which TorchRL 0.15
    names `Collector` (the same class); without the alias `import benchmarl` fails."""
    if not hasattr(torchrl.collectors, "SyncDataCollector"):
        monkeypatch.setattr(
            torchrl.collectors, "SyncDataCollector", torchrl.collectors.Collector, raising=False
        )


def _stand_in_benchmarl(monkeypatch: pytest.MonkeyPatch) -> None:
    """`benchmarl.environments.common` with BenchMARL 1.5.1's `TaskClass.__init__` and
    `Task.get_task(config=...)`, the only parts the task module uses."""

    class TaskClass:
        def __init__(self, name, config):
            self.name = name
            self.config = {} if config is None else config

    class Task(enum.Enum):
        def __new__(cls, *args, **kwargs):
            obj = object.__new__(cls)
            obj._value_ = len(cls.__members__) + 1
            return obj

        def get_task(self, config):
            return self.associated_class()(name=self.name, config=config)

    common = types.ModuleType("benchmarl.environments.common")
    common.Task, common.TaskClass = Task, TaskClass
    for name in ("benchmarl", "benchmarl.environments"):
        monkeypatch.setitem(sys.modules, name, types.ModuleType(name))
    monkeypatch.setitem(sys.modules, "benchmarl.environments.common", common)


def _task_module(monkeypatch: pytest.MonkeyPatch) -> types.ModuleType:
    """The task module, over BenchMARL where it is installed, else over the stand-in."""
    _alias_sync_data_collector(monkeypatch)
    if _benchmarl_installed():  # an importable module: BenchMARL pickles the task
        return importlib.import_module("tests.integration.benchmarl_task")
    _stand_in_benchmarl(monkeypatch)
    spec = importlib.util.spec_from_file_location("swarm_benchmarl_task", TASK_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_docs_page_shows_the_tested_task_class():
    page = (ROOT / "docs" / "other_libraries.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", page, flags=re.DOTALL)
    assert _documented_code() in blocks


def test_task_specs_follow_benchmarls_contract(monkeypatch):
    module = _task_module(monkeypatch)
    task = module.SwarmTask.PAPER_S1.get_task(config={"scenario": "paper_s1"})
    assert task.supports_continuous_actions() and not task.supports_discrete_actions()
    assert module.SwarmTaskClass.env_name() == "swarm_marl"
    num_envs = 3
    # what Experiment._setup_task hands the spec methods: the env inside a TransformedEnv
    base = task.get_env_fun(num_envs=num_envs, continuous_actions=True, seed=0, device="cpu")()
    env = TransformedEnv(base, Compose())
    observation_spec = task.observation_spec(env)
    info_spec = task.info_spec(env)
    action_spec = task.action_spec(env)
    group_map = task.group_map(env)
    assert group_map == GROUPS
    assert task.state_spec(env) is None and task.action_mask_spec(env) is None
    assert task.max_steps(env) == base.engine.config.max_cycles == 40
    for spec in (observation_spec, info_spec, action_spec):
        assert spec.shape == torch.Size([])  # no env batch dimension
        assert set(spec.keys()) == set(group_map)  # nothing at the root
    td = env.rand_step(env.reset())
    for group, agents in group_map.items():
        n = len(agents)
        for spec in (observation_spec, info_spec, action_spec):
            assert spec[group].shape == torch.Size([n])  # the agent axis first
        assert set(observation_spec[group].keys()) == {"observation"}
        assert set(info_spec[group].keys()) == {"info"}
        assert list(action_spec[group].keys(True, True)) == ["action"]  # _check_specs
        action = action_spec[group, "action"]
        assert action.shape == (n, 21)
        # MADDPG's actor output and critic input (where batched specs raise ValueError)
        Composite({group: Composite({"param": Unbounded(shape=list(action.shape))}, shape=(n,))})
        Composite({group: observation_spec[group].clone().update(action_spec[group])})
        # one environment's data is what the specs describe
        assert observation_spec[group].is_in(td[group].select("observation")[0])
        assert action_spec[group].is_in(td[group].select("action")[0])
        assert info_spec[group, "info"].is_in(td["next", group, "info"][0])
        assert td["next", group, "observation"].shape == (
            num_envs,
            *observation_spec[group, "observation"].shape,
        )


@pytest.mark.slow
def test_maddpg_trains_on_the_task_and_logs_per_group_returns(monkeypatch, tmp_path):
    _alias_sync_data_collector(monkeypatch)
    pytest.importorskip("benchmarl")
    # BenchMARL is an optional outside library: imported here, once it is known to be there.
    from benchmarl.algorithms import MaddpgConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    module = _task_module(monkeypatch)
    config = ExperimentConfig.get_from_yaml()
    config.max_n_frames = 160
    config.off_policy_collected_frames_per_batch = 80
    config.off_policy_n_envs_per_worker = 2
    config.off_policy_n_optimizer_steps = 2
    config.off_policy_train_batch_size = 16
    config.off_policy_memory_size = 1_000
    config.evaluation = False
    config.render = False
    config.loggers = ["csv"]
    config.create_json = False
    config.checkpoint_at_end = False
    config.save_folder = str(tmp_path)
    experiment = Experiment(
        task=module.SwarmTask.PAPER_S1.get_task(config={"scenario": "paper_s1"}),
        algorithm_config=MaddpgConfig.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=config,
    )
    experiment.run()
    assert experiment.total_frames == 160
    scalars = {path.stem: path for path in tmp_path.rglob("scalars/*.csv")}

    def last(name: str) -> float:
        return float(scalars[name].read_text().split()[-1].split(",")[1])

    assert "train_commander_loss_actor" in scalars and "train_adversary_loss_actor" in scalars
    commander = last("collection_commander_reward_episode_reward_mean")
    adversary = last("collection_adversary_reward_episode_reward_mean")
    assert commander == pytest.approx(-adversary)  # zero-sum: per-group returns are r, -r
    assert last("collection_reward_episode_reward_mean") == pytest.approx(0.0, abs=1e-4)
