"""The one stopping rule of every behaviour cloning, and the report of a clone before RL.

Every cloner (the executors cloning the scripted tracker, the ``hrl_bc`` coordinator cloning the
Oracle's assignment, MAPPO + imitation cloning the ``scripted`` team policy) trains with
`clone_until_converged`:

- the demonstrations are split in order: the last ``HOLDOUT`` (10%) of them, the latest
  episodes, are held out and never trained on (`holdout_split`);
- after each epoch over the rest, the cloning loss (the teacher's actions' negative
  log-likelihood) is measured on the held-out part;
- cloning stops once that loss has not fallen by a relative ``MIN_REL_IMPROVEMENT`` (0.1%) below
  its best for ``patience`` epochs in a row (`Stopper`), or after ``max_epochs``;
- the weights of the epoch with the lowest held-out loss are restored.

Every cloner has the same defaults (``BC_MAX_EPOCHS`` = 200 epochs at most, ``BC_PATIENCE`` = 5).
Its record (`write_record`: ``bc.json`` in the run folder, and ``bc`` in ``summary.json``) holds the
epochs run, the epoch kept, the train and held-out losses of every epoch, and ``before_rl``
(`before_rl`): the clone's mean validation VDM2C beside its teacher's on the same episodes (the
first ``bc_eval_episodes`` seeds of the validation stream that the trainer's checkpoint choice
reads, `amot_mj.seeds.VALIDATION`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch

from amot_mj import seeds
from amot_mj.io import atomic_write_json

__all__ = ["BC_EVAL_EPISODES", "BC_MAX_EPOCHS", "BC_PATIENCE", "HOLDOUT", "MIN_REL_IMPROVEMENT",
           "RECORD_FIELDS", "TOLERANCE_POINTS", "Stopper", "before_rl", "clone_until_converged",
           "episode_means", "holdout_split", "read_records", "report_table", "stopping_epochs",
           "reward_of", "validation_seeds", "vdm2c_of", "write_record"]

HOLDOUT = 0.1  # share of the demonstrations held out (the last ones)
MIN_REL_IMPROVEMENT = 1e-3  # a held-out loss this much below the best (relative) is progress
BC_MAX_EPOCHS = 200  # the most epochs of every cloner
BC_PATIENCE = 5  # epochs without progress before cloning stops
BC_EVAL_EPISODES = 10  # validation episodes of the before-RL report (0: none)
TOLERANCE_POINTS = 1.0  # a clone this close to its teacher (VDM2C percent points) matches it
SCORES = {"vdm2c": "VDM2C (%)", "reward": "reward x 100 (eq. 3-5)"}  # the report's columns
# what every cloner's record holds (bc.json, summary.json's ``bc``)
RECORD_FIELDS = ("rule", "demonstrations", "train_samples", "heldout_samples", "epochs_run",
                 "epoch_kept", "stopped", "train_loss", "heldout_loss", "train_value_mse",
                 "heldout_value_mse", "before_rl")


def holdout_split(n: int, holdout: float = HOLDOUT) -> int:
    """Where the held-out tail of ``n`` demonstrations starts.

    Args:
        n: The number of demonstrations, at least 2.
        holdout: The share held out, in (0, 1).

    Returns:
        The index of the first held-out demonstration: the last ``max(1, round(n * holdout))``
        are held out, at least one is trained on.

    Raises:
        ValueError: Fewer than 2 demonstrations, or ``holdout`` outside (0, 1).
    """
    if not 0.0 < holdout < 1.0:
        raise ValueError(f"holdout={holdout!r} must be in (0, 1)")
    if n < 2:
        raise ValueError(f"cloning needs at least 2 demonstrations (one held out), got {n}")
    return n - min(max(1, round(n * holdout)), n - 1)


class Stopper:
    """The stopping rule on a sequence of held-out losses, one per epoch.

    Args:
        patience: Epochs in a row without progress after which to stop, at least 1.
        rel: Progress: a loss below ``best - rel * |best|``.
    """

    def __init__(self, patience: int = BC_PATIENCE, rel: float = MIN_REL_IMPROVEMENT):
        if isinstance(patience, bool) or not isinstance(patience, int) or patience < 1:
            raise ValueError(f"patience={patience!r} must be an integer >= 1")
        self.patience, self.rel = patience, rel
        self.epochs, self.best_epoch, self.best = 0, 0, math.inf
        self._ref, self._since = math.inf, 0

    def update(self, loss: float) -> bool:
        """Take the next epoch's held-out loss.

        Args:
            loss: The held-out loss after this epoch.

        Returns:
            Whether cloning should stop now.
        """
        self.epochs += 1
        if loss < self.best:  # the lowest loss: the weights to keep
            self.best, self.best_epoch = loss, self.epochs
        if math.isinf(self._ref) or loss < self._ref - self.rel * abs(self._ref):
            self._ref, self._since = loss, 0
        else:
            self._since += 1
        return self._since >= self.patience


def stopping_epochs(losses, patience: int = BC_PATIENCE,
                    rel: float = MIN_REL_IMPROVEMENT) -> tuple[int, int]:
    """The rule applied to a whole sequence of held-out losses.

    Args:
        losses: The held-out loss after each epoch, in order (the most epochs allowed).
        patience: As `Stopper`'s.
        rel: As `Stopper`'s.

    Returns:
        (epochs run, the 1-based epoch whose weights are kept).
    """
    stop = Stopper(patience, rel)
    for loss in losses:
        if stop.update(float(loss)):
            break
    return stop.epochs, stop.best_epoch


def clone_until_converged(module: torch.nn.Module, train_epoch, heldout_loss,
                          max_epochs: int = BC_MAX_EPOCHS, patience: int = BC_PATIENCE) -> dict:
    """Train ``module`` epoch by epoch until the held-out loss stops falling (`Stopper`), then
    restore the weights of its best epoch.

    Args:
        module: The network trained (its ``state_dict`` is what is kept and restored).
        train_epoch: ``train_epoch() -> (policy NLL, value MSE or None)``: one pass over the
            training part, returning its mean losses.
        heldout_loss: ``heldout_loss() -> (policy NLL, value MSE or None)`` on the held-out part
            (called without gradients).
        max_epochs: The most epochs, at least 1.
        patience: Epochs without progress before stopping.

    Returns:
        The record: ``rule`` (the rule's parameters), ``epochs_run``, ``epoch_kept``, ``stopped``
        (``"converged"`` or ``"max_epochs"``), and per epoch ``train_loss``, ``heldout_loss``,
        ``train_value_mse`` and ``heldout_value_mse`` (empty lists without a value loss).
    """
    if isinstance(max_epochs, bool) or not isinstance(max_epochs, int) or max_epochs < 1:
        raise ValueError(f"max_epochs={max_epochs!r} must be an integer >= 1")
    stop = Stopper(patience)
    rec = {"rule": {"holdout": HOLDOUT, "min_rel_improvement": MIN_REL_IMPROVEMENT,
                    "patience": patience, "max_epochs": max_epochs},
           "train_loss": [], "heldout_loss": [], "train_value_mse": [], "heldout_value_mse": []}
    best_state, converged = None, False
    for _ in range(max_epochs):
        nll, mse = train_epoch()
        with torch.no_grad():
            h_nll, h_mse = heldout_loss()
        for key, v in (("train_loss", nll), ("heldout_loss", h_nll),
                       ("train_value_mse", mse), ("heldout_value_mse", h_mse)):
            if v is not None:
                rec[key].append(float(v))
        converged = stop.update(float(h_nll))
        if stop.best_epoch == stop.epochs:
            best_state = {k: v.detach().clone() for k, v in module.state_dict().items()}
        if converged:
            break
    if best_state is not None:
        module.load_state_dict(best_state)
    rec.update(epochs_run=stop.epochs, epoch_kept=stop.best_epoch,
               stopped="converged" if converged else "max_epochs")
    return rec


def validation_seeds(episodes: int) -> list[int]:
    """The seeds of the before-RL report: the first ``episodes`` of the validation stream, the
    episodes every trainer's checkpoint choice starts from.

    Args:
        episodes: The number of episodes, at least 1.

    Returns:
        The seeds, in order.
    """
    return list(seeds.VALIDATION.check(seeds.VAL_SEED_START, episodes))


def vdm2c_of(reward: float, info: dict) -> float:
    """A step's VDM2C from a gymnasium env's ``info`` (`CoordinatorEnv`: ``reward_vdm2c``, the
    period's mean), as the coordinator's validation rollouts score it.

    Args:
        reward: The step's reward (unused).
        info: The step's info.

    Returns:
        The step's VDM2C, a fraction.
    """
    return float(info.get("reward_vdm2c", info["vdm2c"]))


def reward_of(reward: float, info: dict) -> float:
    """A step's reward: an executor's score (eq. 3-5, at most 2 per step; a single camera has no
    VDM2C, which needs two views), as the executors' validation rollouts score them.

    Args:
        reward: The step's reward.
        info: The step's info (unused).

    Returns:
        ``reward``, a float.
    """
    return float(reward)


def episode_means(env, act, episode_seeds, on_reset=None, value=vdm2c_of) -> list[float]:
    """Mean per step of ``value`` over each episode of a gymnasium env (`ExecutorEnv`,
    `CoordinatorEnv`).

    Args:
        env: The env.
        act: ``act(obs) -> action``.
        episode_seeds: The episodes' seeds.
        on_reset: ``on_reset(seed)`` after each reset (a teacher's reset); None: none.
        value: ``value(reward, info) -> float`` of a step: `vdm2c_of` or `reward_of`.

    Returns:
        One mean per episode.
    """
    out = []
    for s in episode_seeds:
        obs, _ = env.reset(seed=int(s))
        if on_reset is not None:
            on_reset(int(s))
        done, total, steps = False, 0.0, 0
        while not done:
            obs, r, term, trunc, info = env.step(act(obs))
            total += value(r, info)
            steps += 1
            done = term or trunc
        out.append(total / steps)
    return out


def before_rl(clone_scores, teacher_scores, teacher: str, episode_seeds,
              metric: str = "vdm2c") -> dict:
    """The clone's score before RL beside its teacher's, on the same episodes.

    Args:
        clone_scores: The clone's mean score per episode.
        teacher_scores: The teacher's, on the same episodes.
        teacher: What the teacher is, in words.
        episode_seeds: The episodes' seeds.
        metric: What the scores are: ``"vdm2c"`` (a fraction; the coordinator's and the team's)
            or ``"reward"`` (an executor's reward per step, eq. 3-5, at most 2).

    Returns:
        ``split`` (``"validation"``), ``seeds`` (first, last), ``episodes``, ``teacher``,
        ``metric``, ``clone_score`` and ``teacher_score`` (means), ``gap_points`` (teacher minus
        clone, x 100: VDM2C percent points, or hundredths of a reward), and both per-episode
        lists.
    """
    c, t = np.asarray(clone_scores, float), np.asarray(teacher_scores, float)
    return {"split": "validation", "seeds": [int(episode_seeds[0]), int(episode_seeds[-1])],
            "episodes": len(c), "teacher": teacher, "metric": metric,
            "clone_score": float(c.mean()), "teacher_score": float(t.mean()),
            "gap_points": float(100 * (t.mean() - c.mean())),
            "clone_per_episode": c.tolist(), "teacher_per_episode": t.tolist()}


def write_record(run_dir: Path, record: dict) -> dict:
    """Write a cloner's record to ``<run_dir>/bc.json``.

    Args:
        run_dir: The run folder.
        record: The record (`clone_until_converged`'s, with ``demonstrations``,
            ``train_samples``, ``heldout_samples`` and ``before_rl``; None where the report is
            off).

    Returns:
        ``record``, unchanged.

    Raises:
        ValueError: A field of `RECORD_FIELDS` is missing.
    """
    missing = [f for f in RECORD_FIELDS if f not in record]
    if missing:
        raise ValueError(f"cloning record lacks {missing}")
    atomic_write_json(Path(run_dir) / "bc.json", record)
    return record


def read_records(root: Path) -> dict[str, dict]:
    """Every cloning record (``bc.json``) under a folder of runs.

    Args:
        root: A run folder or a folder of them (searched at any depth).

    Returns:
        {run folder relative to ``root`` ("." for ``root`` itself): its record}, sorted.

    Raises:
        FileFormatError: A ``bc.json`` that is not a JSON object.
    """
    from amot_mj.io import read_json

    root = Path(root)
    return {str(f.parent.relative_to(root)): read_json(f, "cloning record")
            for f in sorted(root.rglob("bc.json"))}


def report_table(records: dict[str, dict]) -> str:
    """The before-RL report: each clone's score beside its teacher's, as a markdown table.

    Args:
        records: {run name: cloning record}, as `read_records` gives them.

    Returns:
        The table (run, teacher, epochs kept of run and why cloning stopped, held-out loss at
        the first and the kept epoch, the score, the clone's and the teacher's mean on the
        validation episodes x 100 (VDM2C in percent; an executor's reward per step, which has
        no VDM2C alone), the gap in points and whether the clone is at most
        `TOLERANCE_POINTS` below), then one line counting the clones within it.
    """
    from amot_mj.text import plural

    rows = ["| run | teacher | epoch kept / run | held-out loss (epoch 1 -> kept) | score | clone "
            "| teacher | teacher - clone (points) | at most 1 point below |",
            "|---|---|---|---|---|---|---|---|---|"]
    within = scored = 0
    for name, r in records.items():
        h, b = r.get("heldout_loss") or [float("nan")], r.get("before_rl")
        kept = int(r.get("epoch_kept", 0))
        first, at_kept = h[0], h[kept - 1] if 1 <= kept <= len(h) else float("nan")
        cells = [name, "-" if b is None else b["teacher"],
                 f"{kept} / {r.get('epochs_run', '?')} ({r.get('stopped', '?')})",
                 f"{first:.4f} -> {at_kept:.4f}"]
        if b is None:
            cells += ["-", "-", "-", "-", "not scored"]
        else:
            ok = b["gap_points"] <= TOLERANCE_POINTS
            within, scored = within + ok, scored + 1
            cells += [SCORES.get(b["metric"], b["metric"]), f"{100 * b['clone_score']:.2f}",
                      f"{100 * b['teacher_score']:.2f}", f"{b['gap_points']:+.2f}",
                      "yes" if ok else "no"]
        rows.append("| " + " | ".join(cells) + " |")
    rows.append("")
    rows.append(f"{within} of {plural(scored, 'scored clone')} within "
                f"{TOLERANCE_POINTS:g} point of the teacher before RL "
                f"({plural(len(records), 'cloning record')}).")
    return "\n".join(rows)
