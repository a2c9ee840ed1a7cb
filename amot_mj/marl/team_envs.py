"""E copies of MultiCameraEnv as the multi-agent trainers' batched parallel env
(`amot_mj.envs.team_vector`): in this process, their simulations stepped as one World
(`VecMultiCamera`), or in worker processes (`ShardedVecMultiCamera`)."""

from __future__ import annotations

import numpy as np

from amot_mj import seeds
from amot_mj.config import Config
from amot_mj.encoding import check_action_array, encode_rp
from amot_mj.envs import MultiCameraEnv
from amot_mj.envs.common import EpisodeTally, refuse_layouts
from amot_mj.envs.team_vector import TeamVecEnv, team_step
from amot_mj.sim.world import World


class VecMultiCamera(TeamVecEnv):
    """E copies of `MultiCameraEnv` in this process, in the batched parallel API of
    `amot_mj.envs.team_vector` (``reset() -> obs (E, n, 3m), {"state"}``; ``step(actions (E, n))
    -> obs, rewards, terminations, truncations, infos``, auto-reset). With ``batch`` (the
    default) one `World` over the copies' simulations steps and senses them all at once; each
    copy is left as its own ``step_array`` would leave it (tested bit for bit).

    Episode e of the run (counted over all copies) resets with
    ``amot_mj.seeds.training_seed(stream, seed, e)``: the run's own training block, disjoint
    from validation, evaluation and every other run; ``reset(seed)`` starts the block of
    another training seed.

    **Layouts.** With a config's ``layout`` every copy is a MultiCameraEnv built for the
    largest layout (n and m are that capacity), and each reset draws the episode's layout from
    the reset's seeded generator (so the same episode seed gives the same layout); the actions
    of absent cameras are ignored. Observations and states then carry the presence feature
    (``obs`` (E, n, 4m), ``state`` (E, 4nm), as `MultiCameraEnv` observes them). Events stay
    refused.

    **Entities** (``entities``; on by default with a layout distribution): ``reset`` and
    ``step`` also give, in their infos, ``entities`` (E, n, m, 7) float32, every pair's
    `amot_mj.encoding.entity_features` as `MultiCameraEnv.entities` builds them, and
    ``present`` (E, n) bool, the cameras of each copy's layout; after a step also
    ``final_entities`` and ``final_present`` of the copies whose episode ended (zeros and
    False elsewhere).

    Args:
        cfg: The config of every copy (a layout distribution allowed; events refused).
        n_envs: E, the copies.
        seed: The run's training seed, whose block the episodes draw from.
        stream: The seed stream (the trainer's name, e.g. ``"mappo"``, ``"maddpg"``).
        batch: Step the copies as one `World`; False: one by one, each its own ``step_array``
            (the same numbers).
        entities: Give the entity grid and the present cameras; None: with a layout
            distribution only.

    Raises:
        ConfigError: The config has events.
    """

    with_entities = False  # the infos carry entities and present cameras

    def __init__(self, cfg: Config, n_envs: int, seed: int, stream: str = "mappo",
                 batch: bool = True, entities: bool | None = None):
        refuse_layouts(cfg, "VecMultiCamera (the MARL trainers' copies)", layouts=False)
        self.cfg = cfg
        self._masked = cfg.layout is not None  # the copies encode their presence feature
        self.with_entities = self._masked if entities is None else bool(entities)
        self.envs = [MultiCameraEnv(cfg) for _ in range(n_envs)]
        # batch: the copies step as one World; False: one by one (the same numbers)
        self.world = World.join([e.sim for e in self.envs]) if batch else None
        self.n, self.m = self.envs[0].sim.n, self.envs[0].sim.m
        self.seed, self.stream, self.episodes = seed, stream, 0
        seeds.training_block(stream, seed)  # a bad stream or seed fails here
        self.n_envs = n_envs
        self.tally = EpisodeTally(n_envs)

    def _next_seed(self) -> int:
        s = seeds.training_seed(self.stream, self.seed, self.episodes)
        self.episodes += 1
        return s

    def _obs(self):
        rp = np.stack([e.rp for e in self.envs])  # (E, n, m, 3)
        return rp.reshape(self.n_envs, self.n, -1), rp.reshape(self.n_envs, -1)

    def _entities(self) -> tuple[np.ndarray, np.ndarray]:
        """(entities (E, n, m, 7) float32, present cameras (E, n) bool) of every copy now."""
        return (np.stack([e.entities() for e in self.envs]),
                np.stack([e.sim.cams_present for e in self.envs]))

    def advance(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Step every copy, without the auto-reset (`step` does it).

        Args:
            actions: (E, n) integer actions in 0..8, one per copy and camera.

        Returns:
            (rewards (E,) float64, each copy's step VDM2C; dones (E,) bool, the copies whose
            episode ended).

        Raises:
            RuntimeError: A copy's episode is finished or was never reset.
        """
        envs = self.envs
        for e in envs:
            if e.geometry is None or e.sim.episode_over:
                raise RuntimeError("step called on a finished (or never reset) episode; call "
                                   "reset()")
        acts = np.asarray(actions)
        check_action_array(acts.reshape(-1), acts.size)
        if acts.shape != (self.n_envs, self.n):
            raise ValueError(f"actions must have shape {(self.n_envs, self.n)}, one per copy "
                             f"and camera, got {acts.shape}")
        if self.world is None:  # one by one: each copy's own step
            rewards, dones = np.empty(self.n_envs), np.zeros(self.n_envs, dtype=bool)
            for k, e in enumerate(envs):
                e.step_array(acts[k])
                rewards[k] = e.geometry.metrics["vdm2c"]
                dones[k] = e.sim.episode_over
            return rewards, dones
        self.world.step(acts.astype(np.int64, copy=False))
        g = self.world.observe()
        if self._masked:  # each copy encodes its own presence feature
            for i, e in enumerate(envs):
                e.take_step(g.world(i))
        else:
            rp = encode_rp(self.cfg, g)
            for i, e in enumerate(envs):
                e.take_step(g.world(i), rp[i])
        dones = np.array([e.sim.episode_over for e in envs])
        return g.metrics["vdm2c"].astype(np.float64), dones

    def _reset_copies(self, copies) -> None:
        """Reset the given copies (ascending index) with the next seeds of the run."""
        for k in copies:
            self.envs[k].reset(seed=self._next_seed())

    def reset(self, seed: int | None = None):
        """Reset every copy with its next training seed.

        Args:
            seed: Start the block of that training seed from its first episode; None: go on
                with the run's episode counter.

        Returns:
            ``(obs (E, n, 3m) float32, {"state": (E, 3nm) float32})``; with entities the info
            also holds ``entities`` and ``present`` (see the class doc).
        """
        if seed is not None:
            seeds.training_block(self.stream, seed)  # a bad seed fails here
            self.seed, self.episodes = seed, 0
            self.tally = EpisodeTally(self.n_envs)
        self._reset_copies(range(self.n_envs))
        obs, state = self._obs()
        info = {"state": state}
        if self.with_entities:
            info["entities"], info["present"] = self._entities()
        return obs, info

    def step(self, actions: np.ndarray):
        """Step every copy, resetting those whose episode ended.

        Args:
            actions: (E, n) integer actions in 0..8, one per copy and camera.

        Returns:
            ``(obs, rewards, terminations, truncations, infos)`` as `amot_mj.envs.team_vector`
            describes: obs (E, n, 3m); rewards, terminations and truncations (E, n); infos
            with ``state``, ``final_obs``, ``final_state`` and ``episodes`` (and with entities
            ``entities``, ``present``, ``final_entities`` and ``final_present``).
        """
        rewards, dones = self.advance(actions)
        finished = self.tally.add(rewards, dones)
        final_obs, final_state = self._obs()
        final_obs[~dones] = 0.0
        final_state[~dones] = 0.0
        if self.with_entities:
            final_entities, final_present = self._entities()
            final_entities[~dones], final_present[~dones] = 0.0, False
        if dones.any():
            self._reset_copies(np.flatnonzero(dones))
        obs, state = self._obs()
        out = team_step(obs, state, rewards, dones, finished, final_obs, final_state)
        if self.with_entities:
            out[4]["entities"], out[4]["present"] = self._entities()
            out[4].update(final_entities=final_entities, final_present=final_present)
        return out


def _shard_worker(remote, parent_remote, cfg: Config, count: int) -> None:
    from amot_mj.runtime.workers import serve_forever

    def setup():  # the shard's copies as one World; the main process hands out the seeds
        return VecMultiCamera(cfg, count, seed=0)

    serve_forever(remote, parent_remote, setup, _serve_shard,
                  close=lambda vec: [e.close() for e in vec.envs], ready=True)


def _serve_shard(remote, copies, cmd: str, data) -> None:
    """Answer one command of `ShardedVecMultiCamera` (the worker protocol of
    `amot_mj.runtime.workers.serve_forever`, which handles ``close``)."""
    envs = copies.envs
    if cmd == "step":
        rewards, dones = copies.advance(data)
        remote.send((np.stack([e.rp for e in envs]), rewards, dones))
    elif cmd == "reset":  # [(local index, seed)]
        for i, s in data:
            envs[i].reset(seed=s)
        remote.send(np.stack([envs[i].rp for i, _ in data]))
    else:  # pragma: no cover - a programming error
        raise NotImplementedError(f"ShardedVecMultiCamera worker: unknown command {cmd!r}")


class ShardedVecMultiCamera(VecMultiCamera):
    """`VecMultiCamera` with its copies stepped in ``workers`` processes (contiguous shards).
    The main process hands out the episode seeds in the same order as `VecMultiCamera` (copy
    index order, one counter for the run), so both give the same observations, rewards and
    seeds, step for step (tested).

    Args:
        cfg: The config of every copy (no layouts: they are refused).
        n_envs: E, the copies.
        seed: The run's training seed, whose block the episodes draw from.
        stream: The seed stream (the trainer's name).
        workers: Processes, each stepping a contiguous shard of the copies as one `World`.
    """

    def __init__(self, cfg: Config, n_envs: int, seed: int, stream: str = "mappo",
                 workers: int = 2):
        import multiprocessing as mp

        from amot_mj.runtime.workers import recv, shards

        refuse_layouts(cfg, "ShardedVecMultiCamera (the MARL trainers' copies in worker "
                       "processes; a layout distribution trains with workers=0)")
        self.cfg = cfg
        self.shards = shards(n_envs, workers)  # checks workers first
        self._worker_of = [w for w, shard in enumerate(self.shards) for _ in shard]
        probe = MultiCameraEnv(cfg)
        self.n, self.m = probe.sim.n, probe.sim.m
        probe.close()
        self.seed, self.stream, self.episodes, self.n_envs = seed, stream, 0, n_envs
        seeds.training_block(stream, seed)
        self.tally = EpisodeTally(n_envs)
        ctx = mp.get_context("forkserver" if "forkserver" in mp.get_all_start_methods()
                             else "spawn")
        self.remotes, self.procs = [], []
        for shard in self.shards:
            parent, child = ctx.Pipe()
            p = ctx.Process(target=_shard_worker, args=(child, parent, cfg, len(shard)),
                            daemon=True)
            p.start()
            child.close()
            self.remotes.append(parent)
            self.procs.append(p)
        for w, remote in enumerate(self.remotes):
            recv(remote, w)  # "ready", or the error that made the copies fail
        self._rp = np.zeros((n_envs, self.n, self.m, 3), np.float32)

    def _obs(self):
        rp = self._rp.copy()
        return rp.reshape(self.n_envs, self.n, -1), rp.reshape(self.n_envs, -1)

    def _reset_copies(self, copies) -> None:
        """Reset the given copies (ascending index) with the next seeds of the run."""
        from amot_mj.runtime.workers import recv

        jobs = {}
        for k in copies:
            w = self._worker_of[k]
            jobs.setdefault(w, []).append((k, self._next_seed()))
        for w, items in jobs.items():
            self.remotes[w].send(("reset", [(k - self.shards[w][0], s) for k, s in items]))
        for w, items in jobs.items():
            self._rp[[k for k, _ in items]] = recv(self.remotes[w], w)

    def advance(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Step every shard's copies in its worker, without the auto-reset.

        Args:
            actions: (E, n) integer actions in 0..8, one per copy and camera.

        Returns:
            (rewards (E,), each copy's step VDM2C; dones (E,) bool, the copies whose episode
            ended).
        """
        from amot_mj.runtime.workers import recv

        actions = np.asarray(actions)
        for remote, shard in zip(self.remotes, self.shards, strict=True):
            remote.send(("step", actions[shard[0]:shard[-1] + 1]))
        rewards, dones = np.empty(self.n_envs), np.zeros(self.n_envs, dtype=bool)
        for w, (remote, shard) in enumerate(zip(self.remotes, self.shards, strict=True)):
            rp, r, d = recv(remote, w)
            sl = slice(shard[0], shard[-1] + 1)
            self._rp[sl], rewards[sl], dones[sl] = rp, r, d
        return rewards, dones

    def close(self) -> None:
        """Tell the workers to close their copies and wait for them (10 s each at most)."""
        for remote in self.remotes:
            try:
                remote.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
        for p in self.procs:
            p.join(timeout=10)
        self.remotes, self.procs = [], []

    def __del__(self):  # the daemon workers would outlive a trainer that forgot close()
        if getattr(self, "procs", None):
            self.close()
