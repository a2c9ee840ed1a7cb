"""The report's figures: readable at the docs page's width, and the profile on Oracle-normalised
scores."""

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGE_PX = 870  # about the width of the docs theme's text column


def _png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n", path
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


@pytest.mark.parametrize("sweep", ["table1", "table1_earlier", "occluders", "occluders_timed"])
def test_the_committed_fig5_is_a_grid_shown_near_full_size(sweep):
    """At most 2 columns of panels, scaled to the page by at least 0.8 (a row of five, or a
    3-column grid of 1,386 px, shrinks its ticks below legibility); five panels stack taller
    than wide."""
    w, h = _png_size(ROOT / "results" / sweep / "fig5.png")
    assert PAGE_PX / w >= 0.8, w
    if sweep.startswith("table1"):
        assert h > w, (w, h)


def test_the_grid_takes_two_columns_and_its_legend_a_free_cell(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from amot_mj.report.figures import figure

    class Spec:  # the three fields the figure reads
        presets = ["n4m5", "n4m6", "n4m7"]
        methods = {}
        seeds = [0]

    out = figure(Spec, tmp_path, out=tmp_path / "f.png")
    w, h = _png_size(out)
    assert 900 <= w <= 1100 and h > 0.7 * w  # 2 columns x 2 rows, the fourth cell the legend's


def test_the_profile_divides_each_preset_by_the_oracle(monkeypatch, tmp_path):
    """Scores reach the profile as VDM2C / the Oracle's VDM2C on the same preset: at most 1 and
    equal on a preset whose raw scale differs."""
    import amot_mj.stats
    from amot_mj.report.figures import profile

    seen = {}

    def capture(scores, names, out, title, label):
        seen.update(scores=scores, label=label)
        return out

    monkeypatch.setattr(amot_mj.stats, "performance_profile_figure", capture)

    class Spec:
        presets = ["n4m5", "n6m6"]
        methods = ["hrl"]
        seeds = [0, 1]

    def ev(v):
        return {"vdm2c": {"mean": v}}

    evals = {("oracle", "n4m5", None): ev(0.8), ("oracle", "n6m6", None): ev(0.9),
             ("hrl", "n4m5", 0): ev(0.4), ("hrl", "n4m5", 1): ev(0.6),
             ("hrl", "n6m6", 0): ev(0.45), ("hrl", "n6m6", 1): ev(0.9)}
    assert profile(Spec, evals, tmp_path / "p.png", "test") == tmp_path / "p.png"
    hrl = seen["scores"]["hrl"]  # (seeds, presets)
    assert np.allclose(hrl, [[0.5, 0.5], [0.75, 1.0]]) and hrl.max() <= 1.0
    assert "Oracle-normalised" in seen["label"]
