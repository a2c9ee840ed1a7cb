"""Statistics over training seeds: rliable's interval estimates, a hierarchical bootstrap of
paired differences, and the marl-eval JSON export.

Every learned method has several training seeds, and every seed is evaluated on the same
episodes (the same evaluation seeds). A seed is the unit of replication: intervals that resample
only episodes after averaging over seeds ignore how much another training run would differ.

* `aggregates`: rliable's stratified bootstrap over training seeds (``task_bootstrap=False``:
  the runs of each task are resampled, the tasks kept) of the mean and the IQM over the
  (seed, preset) score matrix, and the probability that one method improves on another.
* `hierarchical_paired`: the difference of two methods on one preset, resampling training seeds
  (each method's independently, as they are different runs) and, inside the resample, the
  evaluation episodes they share (the pairing): a percentile interval.
* `marl_eval_json`: every run's evaluation scores in marl-eval's layout (environment / task /
  algorithm / run / step / metrics, and ``absolute_metrics``), which rliable and marl-eval load
  unchanged.
"""

from __future__ import annotations

import numpy as np

REPS = 10_000  # bootstrap resamples (fixed random state: the same intervals every time)


def hierarchical_paired(a: np.ndarray, b: np.ndarray, reps: int = REPS, confidence: float = 0.95,
                        seed: int = 0) -> tuple[float, float, float]:
    """Mean of ``a - b`` and its percentile interval from a two-level bootstrap.

    ``a``: (seeds_a, episodes), ``b``: (seeds_b, episodes), per-episode scores of each
    training seed on the same evaluation episodes (a method with no training seed has one row).
    Each resample draws seeds of ``a`` and of ``b`` with replacement, and one shared draw of
    episodes (paired), and takes the difference of the means.
    """
    a, b = np.atleast_2d(np.asarray(a, float)), np.atleast_2d(np.asarray(b, float))
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"paired scores need the same episodes, got {a.shape} and {b.shape}")
    rng = np.random.default_rng(seed)
    n_ep = a.shape[1]
    sa = rng.integers(0, len(a), (reps, len(a)))
    sb = rng.integers(0, len(b), (reps, len(b)))
    ep = rng.integers(0, n_ep, (reps, n_ep))
    # mean over resampled seeds of each seed's mean over the resampled episodes
    ma = np.take_along_axis(a[sa], ep[:, None, :], axis=2).mean(axis=(1, 2))
    mb = np.take_along_axis(b[sb], ep[:, None, :], axis=2).mean(axis=(1, 2))
    d = ma - mb
    alpha = (1 - confidence) / 2
    return float(a.mean() - b.mean()), float(np.quantile(d, alpha)), float(np.quantile(d, 1 - alpha))


def aggregates(scores: dict[str, np.ndarray], reference: str | None = None,
               reps: int = 5_000) -> dict:
    """rliable's stratified-bootstrap estimates over training seeds.

    ``scores``: {method: (seeds, presets) array of per-seed evaluation means}. Returns {method:
    {"mean": [point, low, high], "iqm": [...]}}, and with ``reference``, "poi" = {other: [point,
    low, high]}: the probability that ``reference`` improves on each other method.
    """
    import warnings

    from amot_mj.extras import import_extra

    library = import_extra("rliable.library", "cluster", "the interval estimates (rliable)")
    metrics = import_extra("rliable.metrics", "cluster", "the interval estimates (rliable)")

    warnings.filterwarnings("ignore", "random_state is deprecated", FutureWarning)

    def agg(x):
        return np.array([metrics.aggregate_mean(x), metrics.aggregate_iqm(x)])

    point, ci = library.get_interval_estimates(dict(scores), agg, reps=reps,
                                               random_state=np.random.RandomState(0))
    out = {m: {"mean": [float(point[m][0]), float(ci[m][0, 0]), float(ci[m][1, 0])],
               "iqm": [float(point[m][1]), float(ci[m][0, 1]), float(ci[m][1, 1])]}
           for m in scores}
    if reference is not None:
        pairs = {f"{reference},{m}": (scores[reference], scores[m]) for m in scores
                 if m != reference}
        if pairs:
            p, pci = library.get_interval_estimates(pairs, metrics.probability_of_improvement,
                                                    reps=max(reps // 5, 500),
                                                    random_state=np.random.RandomState(0))
            out["poi"] = {k.split(",")[1]: [float(np.ravel(p[k])[0]),
                                            *map(float, np.ravel(pci[k])[:2])] for k in pairs}
    return out


def performance_profile_figure(scores: dict[str, np.ndarray], names: dict, out, title: str,
                               label: str = r"VDM2C %"):
    """Draw rliable's performance profile, one curve per method, with its bootstrap band.

    The profile at tau is the fraction of (seed, preset) runs with a score above tau; the band
    is rliable's stratified-bootstrap 95% interval.

    Args:
        scores: {method: (seeds, presets) array of scores}.
        names: Display names by method (a method missing from it is shown as is).
        out: The PNG to write.
        title: The figure's title.
        label: What a score is, for the axes' labels.

    Returns:
        ``out``, written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import warnings

    import matplotlib.pyplot as plt

    from amot_mj.extras import import_extra

    library = import_extra("rliable.library", "cluster", "the performance profile (rliable)")
    plot_utils = import_extra("rliable.plot_utils", "cluster", "the performance profile (rliable)")

    warnings.filterwarnings("ignore", "random_state is deprecated", FutureWarning)
    lo = min(float(v.min()) for v in scores.values())
    hi = max(float(v.max()) for v in scores.values())
    margin = 0.05 * (hi - lo) or 1.0
    taus = np.linspace(lo - margin, hi + margin, 81)
    prof, prof_ci = library.create_performance_profile(dict(scores), taus, reps=2000)
    fig, ax = plt.subplots(figsize=(8.4, 4.2))
    plot_utils.plot_performance_profiles(
        {names.get(m, m): v for m, v in prof.items()}, taus,
        performance_profile_cis={names.get(m, m): v for m, v in prof_ci.items()}, ax=ax,
        xlabel=label + r" ($\tau$)", ylabel="fraction of runs with score > " + r"$\tau$")
    ax.set_title(title, fontsize=10)
    # beside the axes, where it hides no curve
    ax.legend(fontsize=9, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def marl_eval_json(evals: dict, env_name: str = "amot_mj", metric: str = "vdm2c",
                   steps: dict | None = None) -> dict:
    """{env: {preset: {method: {"run_<seed>": {"step_0": {"step_count": n, metric: [per
    episode]}, "absolute_metrics": {metric: [per episode]}}}}}} from ``evals`` = {(method,
    preset, seed): evaluation result}; per-episode scores x100. ``steps``: {(method, preset,
    seed): the run's environment control steps} for ``step_count`` (0 where unknown)."""
    out: dict = {env_name: {}}
    for (method, preset, seed), r in sorted(evals.items(), key=lambda kv: str(kv[0])):
        per = [100.0 * float(v) for v in r["per_episode"][metric]]
        run = f"run_{0 if seed is None else seed}"
        n = int((steps or {}).get((method, preset, seed), 0))
        out[env_name].setdefault(preset, {}).setdefault(method, {})[run] = {
            "step_0": {"step_count": n, metric: per}, "absolute_metrics": {metric: per}}
    return out


def scores_from_marl_eval(data: dict, metric: str = "vdm2c", env_name: str = "amot_mj") -> dict:
    """{method: (runs, tasks) array of each run's mean absolute metric}, tasks in sorted order:
    the score matrices rliable takes, read back from a `marl_eval_json` file."""
    tasks = sorted(data[env_name])
    methods = sorted({m for t in tasks for m in data[env_name][t]})
    out = {}
    for m in methods:
        runs = sorted(data[env_name][tasks[0]][m])
        out[m] = np.array([[np.mean(data[env_name][t][m][r]["absolute_metrics"][metric])
                            for t in tasks] for r in runs])
    return out
