"""TorchRL TD3 training of the commander: builders, curriculum, loop, checkpoints."""

from swarm_marl.train.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from swarm_marl.train.config import AgentConfig, CurriculumConfig, RunConfig, load_run_config
from swarm_marl.train.curriculum import Curriculum, CurriculumState
from swarm_marl.train.loop import TrainResult, evaluate, train
from swarm_marl.train.policy import PolicyCommander, load_policy

__all__ = [
    "AgentConfig",
    "CheckpointError",
    "Curriculum",
    "CurriculumConfig",
    "CurriculumState",
    "PolicyCommander",
    "RunConfig",
    "TrainResult",
    "evaluate",
    "load_checkpoint",
    "load_policy",
    "load_run_config",
    "save_checkpoint",
    "train",
]
