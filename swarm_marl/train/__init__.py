"""TorchRL TD3 training of the commander: builders, curriculum, loop, checkpoints."""

from swarm_marl.train.checkpoint import (
    CheckpointError,
    load_checkpoint,
    load_policy_file,
    save_checkpoint,
    save_policy,
)
from swarm_marl.train.config import AgentConfig, CurriculumConfig, RunConfig, load_run_config
from swarm_marl.train.curriculum import Curriculum, CurriculumState
from swarm_marl.train.loop import TrainResult, evaluate, train
from swarm_marl.train.policy import PolicyCommander, load_policy
from swarm_marl.train.run_folder import RunFolderError

__all__ = [
    "AgentConfig",
    "CheckpointError",
    "Curriculum",
    "CurriculumConfig",
    "CurriculumState",
    "PolicyCommander",
    "RunConfig",
    "RunFolderError",
    "TrainResult",
    "evaluate",
    "load_checkpoint",
    "load_policy",
    "load_policy_file",
    "load_run_config",
    "save_checkpoint",
    "save_policy",
    "train",
]
