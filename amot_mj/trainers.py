"""The trainers as functions of their settings: `run_executor`, `run_coordinator`, `run_marl`.

Each takes its settings dataclass (`amot_mj.train.settings`), checks it, builds the config,
trains (resuming where ``resume`` is set), writes the run's ``summary.json`` and prints one
summary line; it returns the summary (the executors: one per k). The command line
(``amot-mj train-*``) parses its arguments into the settings and calls the function; a sweep's
Ray task (`amot_mj.cluster.train_task`) calls it in its own process with the settings its job
carries. ``TRAINERS`` maps each trainer's name to its settings class and function.

Everything a training's numbers depend on is set by the training itself (the seeds of torch,
NumPy and the environment copies, torch's thread count), so two trainings in one process give
the numbers each gives alone.
"""

from __future__ import annotations

from pathlib import Path

from amot_mj.cli import config_overrides, run_options
from amot_mj.errors import UsageError
from amot_mj.extras import require
from amot_mj.layouts import check_training_layout
from amot_mj.locks import hold_run
from amot_mj.text import plural
from amot_mj.train.marl_rules import check_entity
from amot_mj.train.settings import CoordinatorSettings, ExecutorSettings, MARLSettings

__all__ = ["TRAINERS", "run", "run_coordinator", "run_executor", "run_marl"]


def run_executor(s: ExecutorSettings) -> list[dict]:
    """Train the executors of ``s``, one run per k under ``<runs_dir>/<run_name>/k<k>``.

    Args:
        s: The executors' settings (checked first).

    Returns:
        Each k's training result, as its run's ``summary.json`` holds it.
    """
    s.check()
    require("train", "training")  # TensorBoard logs
    from amot_mj.config import load_config

    cfg = load_config(s.preset, **config_overrides(s, {
        "episode_steps": "episode_steps", "targets": "executor_targets", "beta": "beta",
        "alpha": "executor_alpha", "cover_bonus": "executor_cover_bonus"}))
    check_training_layout(cfg, "training executors")
    run_dirs = [Path(s.runs_dir) / s.run_name / f"k{k}" for k in s.k]
    _check_run_folders(s, *run_dirs)  # every k's, before the first one trains
    hyper = {"net_arch": s.net_arch, "learning_rate": s.learning_rate}
    if s.bc_steps:
        hyper.update(bc_steps=s.bc_steps, bc_epochs=s.bc_epochs, bc_noise=s.bc_noise,
                     **_cloning(s))
        if s.bc_centre != "mean":  # the default stays out of hyper: earlier runs resume unchanged
            hyper["bc_centre"] = s.bc_centre
    out = []
    for k, run_dir in zip(s.k, run_dirs, strict=True):
        with hold_run(run_dir):  # one writer, until summary.json is written
            from amot_mj.train.phases import summary_line, train_executor, write_summary

            res = train_executor(cfg, k, run_dir, s.total_steps, algo=s.algo, n_envs=s.n_envs,
                                 seed=s.seed, hyper=hyper, batch=s.batch, **run_options(s))
            write_summary(run_dir, res)
        print(summary_line(f"executor k={k} -> {run_dir}", res), flush=True)
        out.append(res)
    return out


def run_coordinator(s: CoordinatorSettings) -> dict:
    """Train the coordinator of ``s`` over its frozen executors (``s.executors``).

    Args:
        s: The coordinator's settings (checked first).

    Returns:
        The training result, as the run's ``summary.json`` holds it.
    """
    s.check()
    require("train", "training")  # TensorBoard logs
    from amot_mj.config import load_config
    from amot_mj.runtime.run_folders import executor_stems

    cfg = load_config(s.preset, **config_overrides(s))
    check_training_layout(cfg, "training a coordinator")
    run_dir = Path(s.runs_dir) / (s.run_name or f"coordinator_{cfg.name}")
    if not executor_stems(Path(s.executors)):
        raise UsageError(f"--executors {s.executors}: no executor models there (k1.pt ... or "
                         "k1/best/policy.pt); give the run folder of `amot-mj train-executor` "
                         "(runs/executors by default) or a folder of shipped k*.pt")
    _check_run_folders(s, run_dir)
    hyper = {k: getattr(s, k) for k in ("policy", "hidden", "row_context", "mask_range",
                                        "net_arch", "ent_coef", "blocks", "heads",
                                        "pooling", "learning_rate", "gamma", "n_steps",
                                        "batch_size", "n_epochs")}
    if s.credit != "joint":
        hyper["credit"] = s.credit
    if s.bc_decisions:
        hyper.update(bc_decisions=s.bc_decisions, bc_epochs=s.bc_epochs, **_cloning(s))
    with hold_run(run_dir):  # one writer, until summary.json is written
        from amot_mj.train.phases import summary_line, train_coordinator, write_summary

        res = train_coordinator(cfg, Path(s.executors), run_dir, s.total_steps,
                                n_envs=s.n_envs, seed=s.seed, hyper=hyper, batch=s.batch,
                                **run_options(s))
        write_summary(run_dir, res)
    print(summary_line(f"coordinator {cfg.name} -> {run_dir}", res), flush=True)
    return res


def run_marl(s: MARLSettings) -> dict:
    """Train the MAPPO or MADDPG baseline of ``s``.

    Args:
        s: The baseline's settings (checked first).

    Returns:
        The training result, as the run's ``summary.json`` holds it.
    """
    s.check()
    require("train", "training")  # TensorBoard logs
    from amot_mj.config import load_config
    from amot_mj.io import atomic_write_json

    cfg = load_config(s.preset, **config_overrides(s))
    check_training_layout(cfg, f"training {s.algo}")
    entity = _marl_entity(s, cfg)
    if s.backend == "warp" and cfg.occluders:
        raise UsageError(f"--backend warp does not model occluders (preset {cfg.name}); use "
                         "--backend native")
    run_dir = Path(s.runs_dir) / (s.run_name or f"{s.algo}_{cfg.name}")
    _check_run_folders(s, run_dir)
    common = dict(total_steps=s.total_steps, n_envs=s.copies, hidden=s.hidden, seed=s.seed,
                  checkpoint_every=s.checkpoint_every, gamma=s.gamma, eval_every=s.eval_every,
                  eval_episodes=s.eval_episodes)
    with hold_run(run_dir):  # one writer, until summary.json is written
        res = _train_marl(s, cfg, run_dir, common, entity)
        atomic_write_json(run_dir / "summary.json", res)
    recent = res["recent_vdm2c"]
    print(f"{s.algo} {cfg.name} -> {run_dir}: {plural(res['num_timesteps'], 'step')}, "
          f"{res['wall_s']:.0f} s, "
          f"{res['steps_per_s']:.0f} steps/s, " + ("no training episode ended yet" if recent is None
                                                    else f"recent training VDM2C {recent:.3f}"),
          flush=True)
    return res


def _cloning(s) -> dict:
    """The stopping rule's and the before-RL report's settings, passed the same way to every
    cloner (`amot_mj.train.cloning`)."""
    return {"bc_patience": s.bc_patience, "bc_eval_episodes": s.bc_eval_episodes}


def _check_run_folders(s, *run_dirs: Path) -> None:
    """Before torch is imported or anything is built: ``--runs-dir`` takes files, and each run
    folder is new (or, with ``--resume``, holds a run); what `prepare_run` checks again."""
    from amot_mj.cli import check_writable
    from amot_mj.runtime.run_folders import check_run_start

    check_writable("--runs-dir", Path(s.runs_dir))
    for run_dir in run_dirs:
        check_run_start(run_dir, s.resume)


def _marl_entity(s: MARLSettings, cfg) -> bool:
    """Whether the run trains the MAPPO generalist (``--policy entity``, or a layout
    distribution, which takes it); UsageError for what it refuses with the config."""
    if cfg.layout is not None and s.algo != "mappo":
        raise UsageError(f"a layout distribution (config field layout) trains the MAPPO "
                         f"generalist (--algo mappo); --algo {s.algo} takes one fixed layout")
    entity = s.algo == "mappo" and (s.policy == "entity" or cfg.layout is not None)
    if not entity and (s.blocks is not None or s.heads is not None
                       or s.critic_blocks is not None):
        raise UsageError("--blocks, --heads and --critic-blocks set the entity policy's "
                         "attention; add --policy "
                         "entity (or a layout distribution, --set 'layout={n: [3, 8], m: [3, "
                         "10]}'), or drop them")
    if entity:
        check_entity(s)
    return entity


def _train_marl(s: MARLSettings, cfg, run_dir: Path, common: dict, entity: bool = False) -> dict:
    from amot_mj.marl.maddpg import MADDPGConfig, train_maddpg
    from amot_mj.marl.mappo import MAPPOConfig, train_mappo

    if s.algo == "mappo":
        lrs = {} if s.lr is None else {"lr": s.lr}
        if s.ent_coef is not None:
            lrs["ent_coef"] = s.ent_coef
        if s.bc_steps:
            lrs.update(bc_steps=s.bc_steps, bc_epochs=s.bc_epochs, **_cloning(s))
        lrs.update({k: getattr(s, k) for k in ("rollout", "epochs", "minibatches")
                    if getattr(s, k) is not None})
        if entity:
            lrs.update(policy="entity", **{k: getattr(s, k) for k in ("blocks", "heads",
                                                                      "critic_blocks")
                                           if getattr(s, k) is not None})
        res = train_mappo(cfg, run_dir, MAPPOConfig(**common, **lrs), s.resume, s.progress,
                          s.stop_after, backend=s.backend, device=s.device, workers=s.workers,
                          batch=s.batch)
    else:
        lrs = {k: v for k, v in (("actor_lr", s.lr), ("critic_lr", s.critic_lr),
                                 ("explore_eps", s.explore_eps), ("tau", s.tau),
                                 ("train_every", s.train_every),
                                 ("temperature", s.temperature)) if v is not None}
        res = train_maddpg(cfg, run_dir, MADDPGConfig(**common, **lrs), s.resume, s.progress,
                           s.stop_after, workers=s.workers, batch=s.batch)
    return res


TRAINERS = {"executor": (ExecutorSettings, run_executor),
            "coordinator": (CoordinatorSettings, run_coordinator),
            "marl": (MARLSettings, run_marl)}


def run(trainer: str, settings):
    """Run the trainer named ``trainer`` with its ``settings``.

    Args:
        trainer: A key of `TRAINERS`: ``"executor"``, ``"coordinator"`` or ``"marl"``.
        settings: That trainer's settings dataclass (`amot_mj.train.settings`).

    Returns:
        What the trainer returns (`run_executor`, `run_coordinator`, `run_marl`).

    Raises:
        UsageError: ``settings`` is not of the trainer's settings class.
    """
    cls, fn = TRAINERS[trainer]
    if not isinstance(settings, cls):
        raise UsageError(f"trainer {trainer} takes {cls.__name__}, not {type(settings).__name__}")
    return fn(settings)
