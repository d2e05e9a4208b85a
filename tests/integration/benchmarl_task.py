"""The BenchMARL task of docs/other_libraries.md: the page shows the code below the marker
line as it is (tests/integration/test_benchmarl_task.py checks that they are the same).

Importing this module needs BenchMARL (`benchmarl.environments.common`).
"""

# --- docs/other_libraries.md: BenchMARL task ---
from benchmarl.environments.common import Task, TaskClass

import swarm_marl


class SwarmTaskClass(TaskClass):
    """swarm_marl's native TorchRL env as a BenchMARL task: groups commander and adversary."""

    def get_env_fun(self, num_envs, continuous_actions, seed, device):
        config = dict(self.config)  # the task YAML, e.g. {scenario: paper_s1}
        return lambda: swarm_marl.make_torchrl_env(
            num_envs=num_envs, seed=seed, device=device, adversary="external", **config
        )

    def supports_continuous_actions(self):
        return True

    def supports_discrete_actions(self):
        return False

    def has_render(self, env):
        return True

    def max_steps(self, env):
        return env.engine.config.max_cycles

    def group_map(self, env):
        return env.group_map  # {"commander": ["commander_0"], "adversary": ["adversary_0"]}

    # BenchMARL takes the specs of one environment: the *_unbatched specs, whose shapes
    # have no env batch dimension (as its own VMAS task returns).
    def observation_spec(self, env):  # per group: the observation (infos below)
        spec = env.full_observation_spec_unbatched.clone()
        for group in self.group_map(env):
            del spec[group, "info"]
        del spec["info"]  # the root episode figures
        return spec

    def info_spec(self, env):  # per group: (group, "info")
        spec = env.full_observation_spec_unbatched.clone()
        for group in self.group_map(env):
            del spec[group, "observation"]
        del spec["info"]
        return spec

    def action_spec(self, env):
        return env.full_action_spec_unbatched

    def state_spec(self, env):
        return None

    def action_mask_spec(self, env):
        return None

    @staticmethod
    def env_name():
        return "swarm_marl"


class SwarmTask(Task):
    PAPER_S1 = None  # SwarmTask.PAPER_S1.get_task(config={"scenario": "paper_s1"})

    @staticmethod
    def associated_class():
        return SwarmTaskClass
