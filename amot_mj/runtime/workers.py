"""ShardedVecEnv: SB3's VecEnv over a few worker processes, each stepping a shard of the copies.

SB3's `SubprocVecEnv` gives every environment copy a process of its own, so each step of each
copy pays an inter-process round trip; for our environments (0.1-1 ms a step) that costs about as
much as the step. Here ``workers`` processes (one per core) each hold a contiguous shard of the
copies and step them in turn, so a vectorised step costs one round trip per worker, and the
shards step in parallel while the trainer's process waits.

Every copy computes exactly what it computes in `DummyVecEnv` (the same seeds, the same
auto-reset with ``terminal_observation``), so a training run gives the same trajectory and the
same weights whatever the number of workers (tested).
"""

from __future__ import annotations

import multiprocessing as mp
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv
from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper, VecEnv

__all__ = ["ShardedVecEnv", "WorkerError", "make_vec_env", "recv", "send_failure",
           "serve_forever", "shards"]


class WorkerError(RuntimeError):
    """A worker process's environment copy raised (its traceback is in the message), or the
    worker died without replying."""


@dataclass
class _Failure:
    text: str  # the worker's traceback


def recv(remote, worker: int):
    """The next reply of ``worker``; a failure there becomes a WorkerError here.

    Args:
        remote: The trainer's end of the pipe to the worker (a ``multiprocessing``
            connection).
        worker: The worker's index, as messages name it.

    Returns:
        What the worker sent.

    Raises:
        WorkerError: The worker sent a failure (its traceback is in the message), or exited
            without replying.
    """
    try:
        reply = remote.recv()
    except (EOFError, ConnectionResetError) as err:
        raise WorkerError(f"worker process {worker} exited without replying "
                          f"({type(err).__name__}); run with workers=0 to see the environment's "
                          "error in this process") from None
    if isinstance(reply, _Failure):
        raise WorkerError(f"an environment copy in worker process {worker} raised:\n{reply.text}")
    return reply


def shards(n: int, workers: int) -> list[list[int]]:
    """Copies 0..n-1 in ``workers`` contiguous shards, as even as can be.

    Args:
        n: The number of environment copies.
        workers: The number of shards, an integer in 1..n.

    Returns:
        ``workers`` lists of copy indices, in order, whose sizes differ by at most one.

    Raises:
        ValueError: ``workers`` is not an integer in 1..n.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= n:
        raise ValueError(f"workers={workers!r} must be an integer in 1..{n} (the copies)")
    bounds = np.linspace(0, n, workers + 1).round().astype(int)
    return [list(range(bounds[w], bounds[w + 1])) for w in range(workers)]


def send_failure(remote) -> None:
    """In a worker: report the exception being handled to the trainer's process.

    Args:
        remote: The worker's end of the pipe; the traceback goes through it, and the trainer's
            `recv` raises it as a WorkerError.
    """
    remote.send(_Failure(traceback.format_exc()))


def serve_forever(remote, parent_remote, setup: Callable[[], Any],
                  answer: Callable[[Any, Any, str, Any], None],
                  close: Callable[[Any], None] = lambda copies: None, ready: bool = False) -> None:
    """The one worker protocol: a worker builds its copies, then answers every ``(cmd, data)``
    the trainer sends until ``"close"`` or until the pipe closes.

    Whatever raises, in the setup or in a command, goes to the trainer as its traceback
    (`send_failure`), where `recv` raises it as a WorkerError; a failed setup ends the worker,
    a failed command does not.

    Args:
        remote: The worker's end of the pipe.
        parent_remote: The trainer's end, closed in the worker first.
        setup: Builds the worker's copies (called once, with no arguments).
        answer: ``answer(remote, copies, cmd, data)`` handles one command and sends its reply.
        close: Called with the copies on ``"close"``, before the pipe closes.
        ready: Whether to send ``"ready"`` once the setup succeeded.
    """
    parent_remote.close()
    try:
        copies = setup()
        if ready:
            remote.send("ready")
    except Exception:  # noqa: BLE001 - reported to the trainer, which raises it
        send_failure(remote)
        return
    while True:
        try:
            cmd, data = remote.recv()
        except (EOFError, KeyboardInterrupt):
            break
        if cmd == "close":
            close(copies)
            remote.close()
            break
        try:
            answer(remote, copies, cmd, data)
        except Exception:  # noqa: BLE001 - reported to the trainer, which raises it
            send_failure(remote)


def _worker(remote, parent_remote, fns_wrapper: CloudpickleWrapper) -> None:
    from stable_baselines3.common.vec_env.patch_gym import _patch_env

    serve_forever(remote, parent_remote, lambda: [_patch_env(fn()) for fn in fns_wrapper.var],
                  _serve, close=lambda envs: [env.close() for env in envs])


def _has(env, name: str) -> bool:
    try:
        env.get_wrapper_attr(name)
        return True
    except AttributeError:
        return False


def _serve(remote, envs, cmd: str, data) -> None:
    """Answer one command of the trainer's process (``close`` is `serve_forever`'s)."""
    from stable_baselines3.common.env_util import is_wrapped

    if cmd == "step":
        out = []
        for env, action in zip(envs, data, strict=True):
            obs, reward, terminated, truncated, info = env.step(action)
            done = terminated or truncated
            info["TimeLimit.truncated"] = truncated and not terminated
            reset_info = {}
            if done:
                info["terminal_observation"] = obs
                obs, reset_info = env.reset()
            out.append((obs, reward, done, info, reset_info))
        remote.send(out)
    elif cmd == "reset":
        remote.send([env.reset(seed=seed, **({"options": options} if options else {}))
                     for env, (seed, options) in zip(envs, data, strict=True)])
    elif cmd == "get_spaces":
        remote.send((envs[0].observation_space, envs[0].action_space))
    elif cmd == "env_method":
        idx, name, args, kwargs = data
        remote.send([envs[i].get_wrapper_attr(name)(*args, **kwargs) for i in idx])
    elif cmd == "get_attr":
        idx, name = data
        remote.send([envs[i].get_wrapper_attr(name) for i in idx])
    elif cmd == "has_attr":
        remote.send(all(_has(env, data) for env in envs))
    elif cmd == "set_attr":
        idx, name, value = data
        for i in idx:
            setattr(envs[i], name, value)
        remote.send(None)
    elif cmd == "is_wrapped":
        idx, cls = data
        remote.send([is_wrapped(envs[i], cls) for i in idx])
    else:  # pragma: no cover - a programming error
        raise NotImplementedError(f"ShardedVecEnv worker: unknown command {cmd!r}")


class ShardedVecEnv(VecEnv):
    """``len(env_fns)`` copies in ``workers`` processes (contiguous shards, as even as can be).

    Args:
        env_fns: One function per copy that builds its environment (in the worker process).
        workers: The number of worker processes, in 1..``len(env_fns)``.
        start_method: The ``multiprocessing`` start method; None: ``"forkserver"`` where
            available, else ``"spawn"``.

    Raises:
        ValueError: ``workers`` is out of range.
        WorkerError: Worker 0 failed to build its copies (another worker's failure surfaces
            at its first reply).
    """

    def __init__(self, env_fns: list[Callable[[], gym.Env]], workers: int = 2,
                 start_method: str | None = None):
        n = len(env_fns)
        if start_method is None:
            start_method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
        ctx = mp.get_context(start_method)
        self.shards = shards(n, workers)
        self._where = [(w, k) for w, shard in enumerate(self.shards) for k in range(len(shard))]
        self.remotes, work_remotes = zip(*[ctx.Pipe() for _ in range(workers)], strict=True)
        self.processes = []
        for shard, work, remote in zip(self.shards, work_remotes, self.remotes, strict=True):
            fns = CloudpickleWrapper([env_fns[i] for i in shard])
            proc = ctx.Process(target=_worker, args=(work, remote, fns), daemon=True)
            proc.start()
            self.processes.append(proc)
            work.close()
        self.waiting, self.closed = False, False
        self.remotes[0].send(("get_spaces", None))
        observation_space, action_space = recv(self.remotes[0], 0)
        super().__init__(n, observation_space, action_space)

    def step_async(self, actions: np.ndarray) -> None:
        """Send every worker its copies' actions; collect the results with `step_wait`.

        Args:
            actions: One action per copy, indexed by copy (shape ``(N, ...)``).
        """
        for remote, shard in zip(self.remotes, self.shards, strict=True):
            remote.send(("step", [actions[i] for i in shard]))
        self.waiting = True

    def step_wait(self):
        """The results of `step_async`.

        Returns:
            ``(obs, rewards (N,) float32, dones (N,) bool, infos)`` in copy order, as
            `DummyVecEnv` returns them; a finished copy is reset, its ``infos`` entry holding
            ``terminal_observation``.
        """
        self.waiting = False
        results = [r for w, remote in enumerate(self.remotes) for r in recv(remote, w)]
        obs, rews, dones, infos, self.reset_infos = zip(*results, strict=True)
        # the dtypes of DummyVecEnv's buffers, so the trainer computes exactly the same numbers
        return (self._stack(obs), np.array(rews, dtype=np.float32), np.array(dones, dtype=bool),
                list(infos))

    def _stack(self, obs) -> np.ndarray:
        return np.stack(obs).astype(self.observation_space.dtype, copy=False)

    def reset(self):
        """Reset every copy with its pending seed and options.

        Returns:
            The first observations, stacked in copy order (shape ``(N, ...)``, the observation
            space's dtype).
        """
        for remote, shard in zip(self.remotes, self.shards, strict=True):
            remote.send(("reset", [(self._seeds[i], self._options[i]) for i in shard]))
        results = [r for w, remote in enumerate(self.remotes) for r in recv(remote, w)]
        obs, self.reset_infos = zip(*results, strict=True)
        self._reset_seeds()
        self._reset_options()
        return self._stack(obs)

    def close(self) -> None:
        """Close the copies and wait for the worker processes to exit (idempotent)."""
        if self.closed:
            return
        for remote in self.remotes:
            try:
                if self.waiting:
                    remote.recv()
                remote.send(("close", None))
            except (EOFError, BrokenPipeError, OSError):
                pass  # a worker that already failed
        for proc in self.processes:
            proc.join()
        for remote in self.remotes:
            remote.close()
        self.closed = True

    def _by_worker(self, indices) -> dict[int, list[int]]:
        out: dict[int, list[int]] = {}
        for i in self._get_indices(indices):
            w, k = self._where[i]
            out.setdefault(w, []).append(k)
        return out

    def _ask(self, cmd: str, indices, *data) -> list[Any]:
        groups = self._by_worker(indices)
        for w, local in groups.items():
            self.remotes[w].send((cmd, (local, *data)))
        return [x for w in groups for x in recv(self.remotes[w], w)]

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        """The attribute ``attr_name`` of the copies at ``indices``.

        Args:
            attr_name: The attribute's name (looked up through the copies' wrappers).
            indices: A copy index, a list of them, or None for all copies.

        Returns:
            One value per copy, grouped by worker (copy order for ascending ``indices``).
        """
        return self._ask("get_attr", indices, attr_name)

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        """Set the attribute ``attr_name`` to ``value`` in the copies at ``indices``.

        Args:
            attr_name: The attribute's name, set on each copy's outermost wrapper.
            value: The value to set (pickled to the workers).
            indices: A copy index, a list of them, or None for all copies.
        """
        groups = self._by_worker(indices)
        for w, local in groups.items():
            self.remotes[w].send(("set_attr", (local, attr_name, value)))
        for w in groups:
            recv(self.remotes[w], w)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs):
        """Call ``method_name(*method_args, **method_kwargs)`` on the copies at ``indices``.

        Args:
            method_name: The method's name (looked up through the copies' wrappers).
            *method_args: Its positional arguments.
            indices: A copy index, a list of them, or None for all copies.
            **method_kwargs: Its keyword arguments.

        Returns:
            One result per copy, grouped by worker (copy order for ascending ``indices``).
        """
        return self._ask("env_method", indices, method_name, method_args, method_kwargs)

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        """Whether each copy at ``indices`` is wrapped in ``wrapper_class``.

        Args:
            wrapper_class: A ``gymnasium.Wrapper`` subclass.
            indices: A copy index, a list of them, or None for all copies.

        Returns:
            One bool per copy, grouped by worker (copy order for ascending ``indices``).
        """
        return self._ask("is_wrapped", indices, wrapper_class)

    def has_attr(self, attr_name: str) -> bool:
        """Whether every copy has the attribute ``attr_name``.

        Args:
            attr_name: The attribute's name (looked up through the copies' wrappers).

        Returns:
            True where every copy of every worker has it.
        """
        for remote in self.remotes:
            remote.send(("has_attr", attr_name))
        return all(recv(remote, w) for w, remote in enumerate(self.remotes))

    def get_images(self) -> Sequence[np.ndarray | None]:  # pragma: no cover - not rendered
        """No images: the copies are not rendered.

        Returns:
            One None per copy.
        """
        return [None] * self.num_envs


def make_vec_env(env_fns: list[Callable[[], gym.Env]], workers: int = 0,
                 batched: type[DummyVecEnv] | None = None) -> VecEnv:
    """The vectorised environment of a trainer's copies.

    Args:
        env_fns: One function per copy that builds its environment.
        workers: 0: every copy in this process; k >= 1: `ShardedVecEnv` with k worker
            processes.
        batched: With ``workers`` 0, a DummyVecEnv subclass that steps the copies as one batch
            (e.g. `amot_mj.train.sb3_envs.ExecutorVecEnv`); None: `DummyVecEnv`. Ignored
            when ``workers`` >= 1.

    Returns:
        The ``batched`` class or `DummyVecEnv` over ``env_fns`` (``workers`` 0), else a
        `ShardedVecEnv`.
    """
    if workers == 0:
        return (batched or DummyVecEnv)(env_fns)
    return ShardedVecEnv(env_fns, workers)
