"""PettingZoo's ``parallel_api_test`` with a policy choosing the actions.

`PolicyDriven` wraps a `MultiCameraEnv` and a policy: ``step`` ignores the actions it is given
(the checker samples them) and steps the env with the policy's actions for the live agents, so
the checker's every rule (spaces, agents, terminations, infos) holds over the trajectories the
policy drives, on whatever layouts the env draws."""

from __future__ import annotations

from pettingzoo.utils.env import ParallelEnv


class PolicyDriven(ParallelEnv):
    """The env, its actions chosen by ``policy`` (an `amot_mj.policies.Policy`)."""

    metadata = {"name": "policy_driven", "render_modes": []}

    def __init__(self, env, policy):
        self.env, self.policy = env, policy
        self.possible_agents = env.possible_agents
        self.chosen: list[dict] = []  # the policy's actions, every step
        self._obs = None

    @property
    def agents(self):
        return self.env.agents

    def observation_space(self, agent):
        return self.env.observation_space(agent)

    def action_space(self, agent):
        return self.env.action_space(agent)

    def reset(self, seed=None, options=None):
        self._obs, infos = self.env.reset(seed=seed, options=options)
        self.policy.reset(seed=seed)
        return self._obs, infos

    def step(self, actions):
        live = {a: self._obs[a] for a in self.env.agents}  # the last step's include the failed
        chosen = self.policy.act(live)
        assert set(chosen) == set(self.env.agents), (sorted(chosen), self.env.agents)
        for agent, a in chosen.items():
            assert self.env.action_space(agent).contains(a), (agent, a)
        self.chosen.append(chosen)
        self._obs, *rest = self.env.step(chosen)
        return (self._obs, *rest)

    def close(self):
        self.env.close()
