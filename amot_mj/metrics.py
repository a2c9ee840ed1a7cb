"""The registry of reported metrics: what evaluation, its one-line summary and the tables show.

Each metric is either a **step** metric (a number per control step from the sensing; an
episode's value is its mean over steps) or an **episode** metric (a summary of the episode's
per-step reconstruction errors, `amot_mj.reconstruction.summarise`). ``scale`` converts the stored
value (a fraction, or metres) to the reported one (percent, or metres). Adding a metric to the
tables and to every evaluation is one entry here (plus its computation in the sensing core or in
`reconstruction.summarise`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from amot_mj import geometry


@dataclass(frozen=True)
class Metric:
    """One reported metric: its key ``name``, table ``label``, ``kind`` (``"step"`` or
    ``"episode"``), ``scale`` from the stored to the reported value, ``unit``, direction
    (``higher_is_better``), format ``fmt``, whether it ``needs_detector``, and for step metrics
    ``compute(covered (..., n, m), tri (..., n, n, m), count) -> (...,)``."""
    name: str
    label: str
    kind: str  # "step" or "episode"
    scale: float  # stored value x scale = reported value
    unit: str
    higher_is_better: bool
    fmt: str = ".2f"
    needs_detector: bool = False  # only where the config's detector is not "none"
    # step metrics: (covered (..., n, m), tri (..., n, n, m)) -> (...,), in the sensing core
    compute: Callable | None = None


REGISTRY: dict[str, Metric] = {m.name: m for m in (
    Metric("vdm2c", "VDM2C", "step", 100.0, "%", True, compute=geometry.vdm2c),
    Metric("m2c", "M2C", "step", 100.0, "%", True, compute=geometry.m2c_share),
    Metric("coverage", "coverage", "step", 100.0, "%", True, compute=geometry.coverage_share),
    Metric("rmse", "RMSE", "episode", 1.0, "m", False, ".3f", True),
    Metric("median_error", "median error", "episode", 1.0, "m", False, ".3f", True),
    Metric("within", "within 0.5 m", "episode", 100.0, "%", True, ".1f", True),
)}


STEP = {k: m for k, m in REGISTRY.items() if m.kind == "step"}


def compute(covered, tri, count=None) -> dict:
    """Every step metric of the registry (VDM2C, M2C, coverage) from a coverage matrix and the
    triangulation angles.

    Args:
        covered: (..., n, m) bool coverage matrix (`amot_mj.geometry.coverage_matrix`).
        tri: (..., n, n, m) triangulation angles in radians
            (`amot_mj.geometry.triangulation_angles`).
        count: (...,) the targets present, where a world has fewer than m; None: m.

    Returns:
        {metric name: (...,) array} for every step metric of `REGISTRY`, as stored: fractions in
            [0, 1].
    """
    return {k: m.compute(covered, tri, count) for k, m in STEP.items()}


def step_metrics() -> tuple[str, ...]:
    """The names of the step metrics, in registry order.

    Returns:
        The keys of `REGISTRY` whose kind is ``"step"``.
    """
    return tuple(k for k, m in REGISTRY.items() if m.kind == "step")


def episode_metrics() -> tuple[str, ...]:
    """The names of the episode metrics, in registry order.

    Returns:
        The keys of `REGISTRY` whose kind is ``"episode"``.
    """
    return tuple(k for k, m in REGISTRY.items() if m.kind == "episode")


def reported(cfg) -> tuple[str, ...]:
    """The metrics an evaluation under ``cfg`` reports (reconstruction needs a detector).

    Args:
        cfg: The evaluated `amot_mj.config.Config`; its ``detector`` decides.

    Returns:
        The keys of `REGISTRY` in order, without those that need a detector where
            ``cfg.detector`` is ``"none"``.
    """
    return tuple(k for k, m in REGISTRY.items()
                 if not m.needs_detector or cfg.detector != "none")
