"""Diagnostic hierarchies: known-good assignments over trained or scripted executors.

They say where a gap of the hierarchy lies:

* ``hrl-oracle-assign``: every ``coordinator_period`` steps the Oracle's best coverage pattern
  (`OracleSolver`, exact over all grid poses) is the assignment; the trained executors track it
  (by default those of the hierarchy shipped for the preset).
* ``scripted-oracle-assign``: the same assignment, tracked by the scripted centring tracker
  (`amot_mj.control.ScriptedExecutor`) with K = m (no assigned target dropped).
* ``midrange-oracle-assign``: the same assignment, tracked by the scripted tracker that centres
  the midrange of its targets instead of their mean (``ScriptedExecutor(centre="midrange")``,
  K = m): what the executors clone with ``--bc-centre midrange``.
* ``scripted-pair-assign``: the best scripted assignment rule we have, no search over poses:
  every period each target goes to the pair of cameras, both within range of it, with the
  widest triangulation angle (capped at 90 degrees; the first such pair on ties), or to the one
  camera in range when there is no pair; the scripted tracker (K = m) follows it.

The strongest of these rules as a full policy, with the tracker that scores best, is the
``scripted`` baseline (`make_scripted`): the pair rule tracked by the midrange tracker. It learns
nothing, and it is what ``mappo_bc`` clones.

If the trained executors fall short of the scripted tracker here, the executors are the
bottleneck; if ``scripted-oracle-assign`` beats the trained hierarchy, the coordinator is.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from gymnasium import spaces

from amot_mj.assets import assets_dir
from amot_mj.control import ScriptedExecutor
from amot_mj.policies.hierarchical import PeriodicAssigner
from amot_mj.policies.names import DIAGNOSTICS  # noqa: F401 - the report reads them here too
from amot_mj.policies.oracle import OracleSolver
from amot_mj.policies.source import executors_only, rule

SCRIPTED = {"scripted-oracle-assign": "mean", "midrange-oracle-assign": "midrange",
            "scripted-pair-assign": "mean"}  # diagnostic -> the scripted tracker's centre


class OracleAssigner:
    """A coordinator with the interface of an SB3 policy (``predict``, spaces) whose assignment is
    the Oracle's best coverage pattern for the current target positions.

    Args:
        env: The `MultiCameraEnv` whose simulation the Oracle searches (the targets' current
            positions are read from it, not from observations).
    """

    def __init__(self, env):
        self.env = env
        self.solver = OracleSolver(env.sim)
        n, m = env.sim.n, env.sim.m  # the hierarchy hands it the rp part of the state S
        self.observation_space = spaces.Box(-np.inf, np.inf, (3 * n * m,), dtype=np.float32)
        self.action_space = spaces.MultiBinary(n * m)

    def predict(self, obs, deterministic: bool = True):
        """The Oracle's best coverage assignment for the current target positions.

        Args:
            obs: The global state (not read).
            deterministic: Unused: the assignment is exact.

        Returns:
            As SB3's ``predict``: ``(assignment (n m,) int8, None)``.
        """
        self.solver.solve(self.env.sim.target_pos.copy())
        return self.solver.last_assignment.reshape(-1).astype(np.int8), None


class PairAssigner:
    """A coordinator (the interface of an SB3 policy) that assigns each target to its best-angled
    pair of cameras in range (see the module doc).

    Args:
        env: The `MultiCameraEnv` whose cameras and targets are read (ground-truth positions,
            not observations).
    """

    def __init__(self, env):
        self.env = env
        n, m = env.sim.n, env.sim.m  # the hierarchy hands it the rp part of the state S
        self.observation_space = spaces.Box(-np.inf, np.inf, (3 * n * m,), dtype=np.float32)
        self.action_space = spaces.MultiBinary(n * m)

    def assignment(self) -> np.ndarray:
        """Each target's best-angled pair of cameras in range (triangulation angle capped at 90
        degrees), or its one camera in range.

        Returns:
            (n, m) bool: camera i should cover target j; a target no camera has in range is
            assigned to none.
        """
        from amot_mj import geometry

        sim, cfg = self.env.sim, self.env.cfg
        xpos, pos = sim.cam_xpos, sim.target_pos
        n, m = sim.n, sim.m
        in_range = geometry.viewing_range(xpos, pos, cfg.range_metric) <= cfg.max_range  # (n, m)
        if cfg.layout is not None:  # only the present cameras and targets (a layout's, or live)
            in_range &= sim.cams_present[:, None] & sim.targets_present[None, :]
        angle = np.minimum(geometry.triangulation_angles(xpos, pos), np.pi / 2)  # (n, n, m)
        ok = in_range[:, None, :] & in_range[None, :, :] & ~np.eye(n, dtype=bool)[..., None]
        score = np.where(ok, angle, -1.0).reshape(n * n, m)
        best = score.argmax(axis=0)
        out = np.zeros((n, m), dtype=bool)
        for j in range(m):
            if score[best[j], j] >= 0:
                a, b = divmod(int(best[j]), n)
                out[[a, b], j] = True
            else:
                out[:, j] = in_range[:, j]  # at most one camera in range
        return out

    def predict(self, obs, deterministic: bool = True):
        """`assignment`, as SB3's ``predict`` returns it.

        Args:
            obs: The global state (not read).
            deterministic: Unused: the rule is deterministic.

        Returns:
            ``((n m,) int8 assignment, None)``.
        """
        return self.assignment().reshape(-1).astype(np.int8), None


def shipped_executors(preset: str) -> Path:
    """The executors of the hierarchy shipped for a preset.

    Args:
        preset: The preset's name (a folder under ``assets/policies/hrl``).

    Returns:
        The executors folder its ``config.json`` names (relative ones resolved from the policy
        folder), or ``assets/policies/executors`` where no hierarchy is shipped for it.
    """
    from amot_mj.io import read_json

    folder = assets_dir() / "policies" / "hrl" / preset
    meta = folder / "config.json"
    if meta.is_file():
        rel = read_json(meta, "hierarchy description", fix="restore the shipped policies (git "
                        "checkout assets/policies)").get("executors")
        if isinstance(rel, str):
            return Path(rel) if Path(rel).is_absolute() else (folder / rel).resolve()
    return assets_dir() / "policies" / "executors"


class LayoutScripted(PeriodicAssigner):
    """The ``scripted`` rule on a `MultiCameraEnv` with a layout distribution: the pair rule
    over the present cameras and targets every ``coordinator_period`` steps, the midrange
    tracker on the env's encoding (absent pairs are zeros and never assigned).

    Args:
        env: The `MultiCameraEnv` it acts on (any layout of its distribution).
        assigner: The `PairAssigner` of ``env``.
        executors: The midrange `ScriptedExecutor` for up to the world's m targets.
    """

    name = "scripted"

    def __init__(self, env, assigner: PairAssigner, executors):
        super().__init__(env)
        self.assigner, self.executors = assigner, executors
        self.period, self.n, self.m = env.cfg.coordinator_period, env.sim.n, env.sim.m
        self.t = 0
        self._assignment = np.zeros((self.n, self.m), dtype=bool)

    def act_array(self, observations: dict) -> np.ndarray:
        """Assign at the start of each period, then track.

        Args:
            observations: The live agents' observations (the rule reads the env's simulation
                and encoding, which they come from).

        Returns:
            (n,) int actions in 0..8, one per camera of the world in agent order.
        """
        from amot_mj.envs.common import pair_presence

        seen = pair_presence(self.env.sim)
        if self.t % self.period == 0:
            self._assignment = self.assigner.assignment()
        self._assignment &= seen  # a camera that failed mid-period is given nothing
        self.t += 1
        return self.executors.act(np.asarray(self.env.rp)[..., :3], self._assignment)


def make_scripted(env, path=None):
    """The ``scripted`` baseline: every ``coordinator_period`` steps each target goes to its
    best-angled pair of cameras in range (`PairAssigner`), and the midrange tracker
    (``ScriptedExecutor(centre="midrange")``, K = m) follows the assignment.

    Args:
        env: The `MultiCameraEnv` it acts on.
        path: Must be None: the baseline loads no weights.

    Returns:
        The `Hierarchical` policy, named ``"scripted"``.

    Raises:
        UsageError: A ``path`` was given.
    """
    from amot_mj.policies.hierarchical import Hierarchical

    if path is not None:
        from amot_mj.errors import UsageError

        raise UsageError(f"method 'scripted' needs no trained weights; drop path={path!r}")
    cfg = env.cfg
    if cfg.layout is not None:  # a new layout at every reset: the world's capacity, masked
        executors = ScriptedExecutor(cfg.replace(max_executor_targets=env.sim.m), "midrange")
        policy = LayoutScripted(env, PairAssigner(env), executors)
    else:
        executors = ScriptedExecutor(cfg.replace(max_executor_targets=cfg.n_targets), "midrange")
        policy = Hierarchical(env, PairAssigner(env), executors)
    policy.name = "scripted"
    policy.source = rule("a rule (best-angled camera pairs, the midrange tracker)")
    return policy


def make_diagnostic(name: str, env, path=None):
    """The diagnostic hierarchy ``name`` (see the module doc) on ``env``.

    Args:
        name: One of `DIAGNOSTICS`.
        env: The `MultiCameraEnv` it acts on.
        path: For ``hrl-oracle-assign``, the executors folder (None: those shipped for the
            preset, `shipped_executors`); the scripted-tracker diagnostics take none.

    Returns:
        The `Hierarchical` policy, named ``name``.

    Raises:
        UsageError: A scripted-tracker diagnostic was given a ``path``.
    """
    from amot_mj.policies.hierarchical import ExecutorBank, Hierarchical

    cfg = env.cfg
    if name in SCRIPTED:
        if path is not None:
            from amot_mj.errors import UsageError

            raise UsageError(f"{name} uses the scripted tracker; drop path={path!r}")
        executors = ScriptedExecutor(cfg.replace(max_executor_targets=cfg.n_targets), SCRIPTED[name])
    else:
        folder = Path(path) if path is not None else shipped_executors(cfg.name)
        executors = ExecutorBank.load(folder, cfg, k_max=cfg.n_targets)
    assigner = PairAssigner(env) if name == "scripted-pair-assign" else OracleAssigner(env)
    policy = Hierarchical(env, assigner, executors)
    policy.name = name
    what = "best-angled camera pairs" if name == "scripted-pair-assign" else "the Oracle's assignment"
    policy.source = (rule(f"a rule ({what}, the {SCRIPTED[name]} tracker)") if name in SCRIPTED
                     else _with_seed(executors_only(folder, path, what), folder, path, cfg.name))
    return policy


def _with_seed(source: dict, folder: Path, given, preset: str) -> dict:
    """``source`` of trained executors with the training seed they came from, as a learned
    policy's source has it: shipped ones that a shipped hierarchy of ``preset`` runs, that
    hierarchy's seed and sweep (``SHIPPED.json``); a folder given, the seed every ``k*/``
    run's ``config.json`` records; None where neither says."""
    from amot_mj.io import read_json
    from amot_mj.policies.source import shipped_record

    seed, sweep = None, None
    if given is None:
        hierarchy = assets_dir() / "policies" / "hrl" / preset
        record = shipped_record(hierarchy) if (hierarchy / "config.json").is_file() else None
        if record and Path(folder).resolve() == shipped_executors(preset).resolve():
            seed, sweep = record["training_seed"], record["sweep"]
    else:
        found = set()
        for f in [Path(folder) / "config.json", *sorted(Path(folder).glob("k*/config.json"))]:
            try:
                found.add(read_json(f, "run record").get("seed"))
            except (ValueError, AttributeError):  # missing, unreadable, too large or deep
                continue
        if len(found) == 1 and isinstance(next(iter(found)), int):
            seed = next(iter(found))
    out = {**source, "training_seed": seed}
    if sweep is not None:
        out["sweep"] = sweep
    out["text"] = (f"{source['text']}, training seed {'unknown' if seed is None else seed}"
                   + (f" (sweep {sweep})" if sweep is not None else ""))
    return out
