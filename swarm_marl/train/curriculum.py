"""Curriculum bookkeeping: the current stage and when to move to the next."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from swarm_marl.train.config import CurriculumConfig, StageConfig


@dataclass
class CurriculumState:
    """Where a run stands; saved in checkpoints."""

    stage: int = 0
    stage_start_frames: int = 0
    hold: int = 0  # consecutive evaluations at or above the threshold

    def to_dict(self) -> dict[str, int]:
        return asdict(self)


class Curriculum:
    """Ordered stages with promotion rules (threshold held `hold` times, or frame budget).

    A stage's `frames` is where it ends at the latest, counted in total run frames.
    """

    def __init__(self, config: CurriculumConfig, state: CurriculumState | None = None) -> None:
        self.config = config
        self.state = state or CurriculumState()

    @property
    def stage(self) -> StageConfig:
        return self.config.stages[self.state.stage]

    @property
    def is_last(self) -> bool:
        return self.state.stage == len(self.config.stages) - 1

    def after_evaluation(self, metrics: dict[str, float], frames: int) -> bool:
        """Record an evaluation; returns True when the run moves to the next stage."""
        rule = self.stage.promotion
        value = metrics.get(rule.metric, math.nan)
        if rule.threshold is not None and not math.isnan(value):
            better = (
                value <= rule.threshold if rule.metric == "leak_rate" else value >= rule.threshold
            )
            self.state.hold = self.state.hold + 1 if better else 0
            if self.state.hold >= rule.hold:
                return self._advance(frames)
        return self.check_budget(frames)

    def check_budget(self, frames: int) -> bool:
        """Move on when the stage's frame budget is spent; True if the stage changed."""
        rule = self.stage.promotion
        if rule.frames is not None and frames >= rule.frames:
            return self._advance(frames)
        return False

    def _advance(self, frames: int) -> bool:
        if self.is_last:
            return False
        self.state = CurriculumState(stage=self.state.stage + 1, stage_start_frames=frames)
        return True
