"""Train the MAPPO or MADDPG baseline on MultiCameraEnv; saves under runs/<run_name>/."""

from __future__ import annotations

import sys
from pathlib import Path

from amot_mj.cli import (
    check_range,
    check_training_args,
    config_overrides,
    parse,
    run_main,
)
from amot_mj.errors import UsageError
from amot_mj.locks import keep_locked, lock_scope
from amot_mj.train.settings import MARLSettings


@lock_scope
def main(argv=None):
    """Run ``amot-mj train-marl`` with ``argv`` (default: the command line)."""
    a = parse(MARLSettings, argv)
    if a.algo not in ("mappo", "maddpg"):
        raise UsageError(f"--algo {a.algo!r} is not mappo or maddpg")
    check_training_args(a)
    check_range("hidden", a.hidden, 1, 4096)
    for name in ("lr", "critic_lr"):
        value = getattr(a, name)
        if value is not None and not (isinstance(value, float) and 0.0 < value < 1.0):
            raise UsageError(f"--{name.replace('_', '-')} {value!r} must be in (0, 1)")
    if a.backend not in ("native", "warp"):
        raise UsageError(f"--backend {a.backend!r} is not native or warp")
    if a.backend == "warp" and a.algo != "mappo":
        raise UsageError("--backend warp runs MAPPO only (MADDPG's replay loop stays native)")
    if a.num_worlds is not None:
        if a.backend != "warp":
            raise UsageError("--num-worlds needs --backend warp")
        check_range("num_worlds", a.num_worlds, 1, 1_000_000)
        a.n_envs = a.num_worlds
    if not 0 <= a.workers <= a.n_envs:
        raise UsageError(f"--workers {a.workers} must be in 0..--n-envs ({a.n_envs})")
    if a.workers and a.backend != "native":
        raise UsageError("--workers steps native copies; the warp backend batches its worlds")
    if a.critic_lr is not None and a.algo != "maddpg":
        raise UsageError("--critic-lr is a MADDPG setting (MAPPO's --lr covers its critic)")
    if a.ent_coef is not None and (a.algo != "mappo" or not 0.0 <= a.ent_coef < 1.0):
        raise UsageError(f"--ent-coef {a.ent_coef!r} is a MAPPO setting in [0, 1)")
    if a.explore_eps is not None and (a.algo != "maddpg" or not 0.0 <= a.explore_eps < 1.0):
        raise UsageError(f"--explore-eps {a.explore_eps!r} is a MADDPG setting in [0, 1)")
    if not (isinstance(a.gamma, float) and 0.0 < a.gamma < 1.0):
        raise UsageError(f"--gamma {a.gamma!r} must be in (0, 1)")
    check_range("eval_episodes", a.eval_episodes, 1, 1000)
    check_range("bc_epochs", a.bc_epochs, 1, 10_000)
    if a.bc_steps and (a.algo != "mappo" or a.backend != "native"):
        raise UsageError("--bc-steps clones the scripted policy into MAPPO (native backend) only")
    check_range("bc_steps", a.bc_steps, 0, max(a.total_steps - 1, 0))
    from amot_mj.config import load_config
    from amot_mj.io import atomic_write_json
    from amot_mj.marl.maddpg import MADDPGConfig, train_maddpg
    from amot_mj.marl.mappo import MAPPOConfig, train_mappo

    cfg = load_config(a.preset, **config_overrides(a))
    if a.backend == "warp" and cfg.occluders:
        raise UsageError(f"--backend warp does not model occluders (preset {cfg.name}); use "
                         "--backend native")
    run_dir = Path(a.runs_dir) / (a.run_name or f"{a.algo}_{cfg.name}")
    keep_locked(run_dir)  # until summary.json is written
    common = dict(total_steps=a.total_steps, n_envs=a.n_envs, hidden=a.hidden, seed=a.seed,
                  checkpoint_every=a.checkpoint_every, gamma=a.gamma, eval_every=a.eval_every,
                  eval_episodes=a.eval_episodes)
    if a.algo == "mappo":
        lrs = {} if a.lr is None else {"lr": a.lr}
        if a.ent_coef is not None:
            lrs["ent_coef"] = a.ent_coef
        if a.bc_steps:
            lrs.update(bc_steps=a.bc_steps, bc_epochs=a.bc_epochs)
        res = train_mappo(cfg, run_dir, MAPPOConfig(**common, **lrs), a.resume, a.progress,
                          a.stop_after, backend=a.backend, device=a.device, workers=a.workers,
                          batch=a.batch)
    else:
        lrs = {k: v for k, v in (("actor_lr", a.lr), ("critic_lr", a.critic_lr),
                                 ("explore_eps", a.explore_eps)) if v is not None}
        res = train_maddpg(cfg, run_dir, MADDPGConfig(**common, **lrs), a.resume, a.progress,
                           a.stop_after, workers=a.workers, batch=a.batch)
    atomic_write_json(run_dir / "summary.json", res)
    recent = res["recent_vdm2c"]
    print(f"{a.algo} {cfg.name} -> {run_dir}: {res['num_timesteps']} steps, {res['wall_s']:.0f} s, "
          f"{res['steps_per_s']:.0f} steps/s, " + ("no training episode ended yet" if recent is None
                                                    else f"recent training VDM2C {recent:.3f}"))


if __name__ == "__main__":
    sys.exit(run_main(main))
