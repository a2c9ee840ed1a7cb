"""`BatchedVec`: the batched MuJoCo Warp env (`amot_mj.envs.warp.BatchedMultiCameraEnv`) in
the multi-agent trainers' batched parallel API (`amot_mj.envs.team_vector`), kept on the device."""

from __future__ import annotations

from typing import TYPE_CHECKING

from amot_mj.config import Config
from amot_mj.envs.common import EpisodeTally
from amot_mj.envs.team_vector import TeamVecEnv, team_step
from amot_mj.envs.warp import BatchedMultiCameraEnv

if TYPE_CHECKING:
    import torch

__all__ = ["BatchedVec"]


class BatchedVec(TeamVecEnv):
    """A `BatchedMultiCameraEnv` in the batched parallel API of the multi-agent trainers
    (`amot_mj.envs.team_vector`, as `amot_mj.marl.team_envs.VecMultiCamera`), kept on the
    device: ``reset() -> obs (E, n, 3m), {"state"}``, ``step(actions (E, n)) -> obs, rewards,
    terminations, truncations, infos``, every array a torch tensor on the env's device (no host
    copy; ``infos["episodes"]``, the (return, mean VDM2C) of the episodes that ended, is the one
    host list, built only on the steps where episodes end). MAPPO's resident loop
    (`amot_mj.marl.mappo`) consumes these tensors directly. The worlds' targets draw from one
    device stream seeded with the run's first training seed (`amot_mj.seeds`, stream and
    training seed as the native copies).

    Args:
        cfg: The config of every copy (as `BatchedMultiCameraEnv` takes it).
        n_envs: E, the copies (the batch's worlds).
        seed: The run's training seed; the streams start at
            ``amot_mj.seeds.training_seed(stream, seed, 0)``.
        stream: The seed stream (the trainer's name, e.g. ``"mappo"``).
        device: ``"cpu"`` (Warp's CPU backend), ``"cuda"`` or ``"cuda:k"``.

    Raises:
        ConfigError: As `BatchedMultiCameraEnv`.
        UsageError: As `BatchedMultiCameraEnv`; or an unknown stream or a bad training seed.
        ImportError: As `BatchedMultiCameraEnv`.
    """

    def __init__(self, cfg: Config, n_envs: int, seed: int, stream: str = "mappo",
                 device: str = "cpu"):
        import torch

        from amot_mj import seeds

        self.env = BatchedMultiCameraEnv(cfg, n_envs, device)
        self.n, self.m, self.n_envs = self.env.n, self.env.m, n_envs
        self.device = self.env.torch_device
        self.seed, self.stream, self.episodes = seed, stream, 0
        self._first_seed = seeds.training_seed(stream, seed, 0)
        self.tally = EpisodeTally(n_envs, torch, self.device)

    def _state(self, obs: torch.Tensor) -> torch.Tensor:
        return obs.reshape(self.n_envs, -1)

    def reset(self, seed: int | None = None):
        """Start the next episodes of all copies, the batch reseeded from the run's stream (its
        first seed plus the episodes begun so far).

        Args:
            seed: None: the run's stream goes on; a training seed: start that seed's stream
                (and count its episodes afresh).

        Returns:
            A tuple ``(obs, infos)`` of torch tensors on the device: obs (E, n, 3m) float32;
                infos ``{"state": (E, 3nm)}``, each copy's observation flattened.

        Raises:
            UsageError: ``seed`` is not a valid training seed.
        """
        import torch

        if seed is not None:
            from amot_mj import seeds

            self._first_seed, self.seed, self.episodes = (seeds.training_seed(self.stream, seed, 0),
                                                          seed, 0)
            self.tally = EpisodeTally(self.n_envs, torch, self.device)
        obs, _ = self.env.reset(seed=(self._first_seed + self.episodes) % 2 ** 63)
        self.episodes += self.n_envs
        return obs, {"state": self._state(obs)}

    def step(self, actions: torch.Tensor):
        """Step every copy; ended copies are already reset in ``obs`` and ``infos["state"]``.

        Args:
            actions: (E, n) integer tensor, each in 0..8, one per copy and camera.

        Returns:
            A tuple ``(obs, rewards, terminations, truncations, infos)`` as
                `amot_mj.envs.team_vector` describes, torch tensors on the device: rewards
                (E, n) the step's VDM2C, terminations (E, n) all False, truncations (E, n)
                bool; ``infos["episodes"]`` is the host list of the ended episodes'
                (return, mean VDM2C).

        Raises:
            RuntimeError: `reset` has not run.
            TypeError: ``actions`` does not convert to a tensor.
            ValueError: ``actions`` has the wrong shape, is not integer, or lies outside 0..8.
        """
        import torch

        obs, reward, _, done, info = self.env.step(actions)
        finished = self.tally.add(reward.double(), done)
        final_obs = torch.zeros_like(obs)
        if finished:
            final_obs[done] = info["final_obs"][done]
            self.episodes += len(finished)
        return team_step(obs, self._state(obs), reward, done, finished, final_obs,
                         self._state(final_obs))
