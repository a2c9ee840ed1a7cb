#!/usr/bin/env python
"""What bounds MAPPO + imitation's clone: the scripted team policy's demonstrations (as
``mappo_bc`` records them) cloned under the same stopping rule by three inputs, each with the
held-out cloning loss and the share of held-out actions matched:

- ``local``: the camera's local observation and its one-hot (the MAPPO actor's input);
- ``local+assignment``: and the targets the teacher assigned to it (what its tracker follows,
  chosen from the global state every ``coordinator_period`` steps and held in between);
- ``global``: the global state and the camera's one-hot.

    python scripts/clone_limits.py --preset n4m5 --steps 20000 --out results/clone_limits.json
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from amot_mj.cli import arg, check_out, check_range, parse, run_main

INPUTS = ("local", "local+assignment", "global")


@dataclass
class Args:
    """Clone the scripted team policy from three inputs; held-out loss and agreement of each."""

    preset: str = arg("n4m5", "config preset or YAML path")
    steps: int = arg(20_000, "demonstration control steps (the last tenth held out)")
    hidden: int = arg(64, "hidden width of each clone (two tanh layers)")
    seed: int = arg(0, "training seed of the demonstrations and the clones")
    out: str | None = arg(None, "write the results as JSON here")


def fit(x, y, hidden: int, seed: int) -> dict:
    """Clone labels ``y`` (N,) from inputs ``x`` (N, d) under the stopping rule of every cloner.

    Args:
        x: (N, d) float32 inputs, in the order recorded.
        y: (N,) int64 actions in 0..8.
        hidden: Hidden width.
        seed: Seeds the weights and the shuffling.

    Returns:
        ``epochs_run``, ``epoch_kept``, ``heldout_loss`` (at the kept epoch) and
        ``heldout_agreement`` (share of held-out actions the greedy clone matches).
    """
    import torch

    from amot_mj.policies.networks import mlp
    from amot_mj.train import cloning

    torch.manual_seed(seed)
    net = mlp([x.shape[1], hidden, hidden, 9], out_gain=0.01)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    gen = torch.Generator().manual_seed(seed)
    cut = cloning.holdout_split(len(x))
    x, y = torch.as_tensor(x), torch.as_tensor(y)
    loss_fn = torch.nn.CrossEntropyLoss()

    def train_epoch():
        perm, total = torch.randperm(cut, generator=gen), 0.0
        for i in range(0, cut, 256):
            idx = perm[i:i + 256]
            loss = loss_fn(net(x[idx]), y[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        return total / cut, None

    rec = cloning.clone_until_converged(
        net, train_epoch, lambda: (loss_fn(net(x[cut:]), y[cut:]).item(), None))
    with torch.no_grad():
        agree = (net(x[cut:]).argmax(-1) == y[cut:]).float().mean().item()
    return {"epochs_run": rec["epochs_run"], "epoch_kept": rec["epoch_kept"],
            "heldout_loss": rec["heldout_loss"][rec["epoch_kept"] - 1],
            "heldout_agreement": agree}


def main(argv=None) -> dict:
    a = parse(Args, argv)
    check_range("steps", a.steps, 20, 10_000_000)
    check_range("hidden", a.hidden, 1, 4096)
    if a.out is not None:
        check_out("out", a.out, (".json",))
    import numpy as np

    from amot_mj import threads
    from amot_mj.config import load_config
    from amot_mj.train.imitation import collect_scripted_team_steps

    threads.for_training()
    cfg = load_config(a.preset)
    given: list = []
    obs, state, act, _ = collect_scripted_team_steps(cfg, a.steps, a.seed, 0.95,
                                                     assignments=given)
    n = obs.shape[1]
    ids = np.broadcast_to(np.eye(n, dtype=np.float32), (len(obs), n, n))
    inputs = {"local": np.concatenate([obs, ids], -1),
              "local+assignment": np.concatenate([obs, ids, np.stack(given).astype(np.float32)],
                                                 -1),
              "global": np.concatenate([np.repeat(state[:, None], n, 1), ids], -1)}
    # one row per (step, camera), the steps in order so that the held-out tail is the latest
    out = {"preset": cfg.name, "steps": a.steps, "hidden": a.hidden, "seed": a.seed,
           "clones": {k: fit(v.reshape(len(obs) * n, -1), act.reshape(-1), a.hidden, a.seed)
                      for k, v in inputs.items()}}
    print(f"{'input':<18} {'epochs (kept)':>14} {'held-out NLL':>13} {'agreement':>10}")
    for k, r in out["clones"].items():
        print(f"{k:<18} {r['epochs_run']:>9} ({r['epoch_kept']:>3}) {r['heldout_loss']:>13.4f} "
              f"{100 * r['heldout_agreement']:>9.1f}%")
    if a.out is not None:
        from pathlib import Path

        from amot_mj.io import atomic_write_json

        atomic_write_json(Path(a.out), out)
    return out


if __name__ == "__main__":
    sys.exit(run_main(main))
