"""One action rule for every view: float dtypes only, finite values clipped, NaN/inf errors."""

import logging
import warnings

import gymnasium
import numpy as np
import pytest
import torch

from swarm_marl import make_torchrl_env, swarm_engagement_v0
from swarm_marl.views.gymnasium_env import ENV_ID

SIZE = 21


class Parallel:
    name = "commander_0"

    def __init__(self):
        self.env = swarm_engagement_v0.parallel_env(scenario="paper_s2")
        self.env.reset(seed=0)

    def step(self, action):
        return self.env.step({"commander_0": action})[0]["commander_0"]

    def state(self):
        return self.env.state()


class Aec(Parallel):
    def __init__(self):
        self.env = swarm_engagement_v0.env(scenario="paper_s2")
        self.env.reset(seed=0)

    def step(self, action):
        self.env.step(action)
        return self.env.observe("commander_0")


class Gymnasium(Parallel):
    name = "commander"

    def __init__(self):
        self.env = gymnasium.make(ENV_ID, scenario="paper_s2").unwrapped
        self.env.reset(seed=0)

    def step(self, action):
        return self.env.step(action)[0]

    def state(self):
        return self.env.engine.commander_state.clone().numpy()


class TorchRL(Parallel):
    name = "commander"

    def __init__(self):
        self.env = make_torchrl_env("paper_s2", num_envs=1, seed=0)
        self.td = self.env.reset()

    def step(self, action):
        self.td["commander", "action"] = torch.as_tensor(action)[None, None]
        return self.env.step(self.td)["next", "commander", "observation"][0, 0].numpy()

    def state(self):
        return self.env.engine.commander_state.clone().numpy()


VIEWS = {"parallel": Parallel, "aec": Aec, "gymnasium": Gymnasium, "torchrl": TorchRL}
every_view = pytest.mark.parametrize("view", VIEWS.values(), ids=VIEWS.keys())


def as_view_input(view, array):
    """Arrays for the numpy views, tensors for TorchRL."""
    return torch.from_numpy(array) if view is TorchRL else array


@every_view
@pytest.mark.parametrize("dtype", [np.float16, np.float32, np.float64])
def test_float_dtypes_are_accepted_and_mean_the_same(view, dtype):
    action = (np.arange(SIZE) - 10) / 16  # exact in every float dtype
    a, b = view(), view()
    np.testing.assert_array_equal(
        a.step(as_view_input(view, action.astype(dtype))),
        b.step(as_view_input(view, action.astype(np.float32))),
    )


@every_view
@pytest.mark.parametrize("dtype", [np.int32, np.int64, np.uint8, np.bool_, np.complex64])
def test_other_dtypes_are_type_errors_and_leave_the_env_usable(view, dtype):
    env = view()
    before = env.state()
    with pytest.raises(TypeError, match=rf"{env.name}: action dtype must be floating point"):
        env.step(as_view_input(view, np.zeros(SIZE, dtype)))
    np.testing.assert_array_equal(env.state(), before)
    env.step(as_view_input(view, np.zeros(SIZE, np.float32)))


def test_object_arrays_and_int_lists_are_type_errors():
    env = Parallel()
    for action in (np.array(["a"] * SIZE), [0] * SIZE, [None] * SIZE):
        with pytest.raises(TypeError, match="float16, float32 or float64"):
            env.step(action)
    env.step([0.0] * SIZE)  # a list of floats is float64


@every_view
def test_huge_finite_float64_is_clipped_not_reported_as_inf(view):
    a, b = view(), view()
    huge = np.full(SIZE, 1e300)
    huge[::2] = -1e300
    one = np.sign(huge).astype(np.float32)
    np.testing.assert_array_equal(a.step(as_view_input(view, huge)), b.step(one))


@every_view
@pytest.mark.parametrize(
    ("value", "message"),
    [(np.nan, "contains NaN$"), (np.inf, "contains inf$"), (None, "contains NaN and inf$")],
    ids=["nan", "inf", "both"],
)
def test_nan_and_inf_are_value_errors_saying_which(view, value, message):
    env = view()
    before = env.state()
    action = np.zeros(SIZE, np.float32)
    if value is None:
        action[0], action[1] = np.nan, -np.inf
    else:
        action[3] = value
    with pytest.raises(ValueError, match=f"{env.name}: action {message}"):
        env.step(as_view_input(view, action))
    np.testing.assert_array_equal(env.state(), before)
    env.step(as_view_input(view, np.zeros(SIZE, np.float32)))


def test_aec_clips_without_a_warning_per_step(caplog):
    from pettingzoo.utils.env_logger import EnvLogger

    env = swarm_engagement_v0.env(scenario="paper_s2", adversary="external")
    env.reset(seed=0)
    EnvLogger.flush()
    with warnings.catch_warnings(), caplog.at_level(logging.WARNING):
        warnings.simplefilter("error")
        for _ in range(6):
            env.step(np.full(SIZE, 3.0, np.float32))
    assert not caplog.records and not EnvLogger.mqueue  # PettingZoo warns through logging


def test_aec_reports_a_bad_action_at_the_agent_that_gave_it():
    env = swarm_engagement_v0.env(scenario="paper_s2", adversary="external")
    env.reset(seed=0)
    assert env.agent_selection == "commander_0"
    with pytest.raises(ValueError, match=r"commander_0: action must have shape \(21,\)"):
        env.step(np.zeros(3, np.float32))
    assert env.agent_selection == "commander_0"  # nothing stored; the turn is still its
    env.step(np.zeros(SIZE, np.float32))
    env.step(np.zeros(SIZE, np.float32))
    assert env.agent_selection == "commander_0"
