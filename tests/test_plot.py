"""`amot-mj plot RUN`: a run folder's learning curves (progress.csv, validation) to a PNG, and
one-line refusals of a folder that is not a run."""

import matplotlib.image as mpimg
import numpy as np
import pytest

from amot_mj.cli import run_main
from amot_mj.commands import plot


def _png(path):
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 300 and img.shape[1] > 800
    return img


@pytest.mark.slow
def test_a_tiny_training_run_is_plotted(tmp_path, capsys):
    from amot_mj.commands import train_marl

    argv = ["--algo", "mappo", "--preset", "n4m5", "--total-steps", "400", "--n-envs", "1",
            "--hidden", "8", "--eval-every", "200", "--eval-episodes", "1",
            "--checkpoint-every", "200", "--set", "episode_steps=20", "--runs-dir", str(tmp_path),
            "--run-name", "tiny", "--no-progress"]
    assert run_main(train_marl.main, argv) == 0
    run = tmp_path / "tiny"
    assert (run / "progress.csv").is_file() and (run / "validation.csv").is_file()
    capsys.readouterr()
    assert run_main(plot.main, [str(run)]) == 0
    out = capsys.readouterr().out
    assert f"wrote {run / 'curves.png'} (1 run, 20 training episodes)" in out, out
    img = _png(run / "curves.png")
    assert img[..., :3].std() > 0.05  # curves, not a blank canvas


def _progress(run, rows):
    run.mkdir(parents=True)
    lines = ["env_steps,wall_s,episode_reward,episode_vdm2c"]
    lines += [f"{20 * (i + 1)},{0.1 * i:.2f},{r:.5f},{v:.5f}" for i, (r, v) in enumerate(rows)]
    (run / "progress.csv").write_text("\n".join(lines) + "\n")


def test_a_folder_of_runs_draws_one_line_each_with_its_validations(tmp_path, capsys):
    rng = np.random.default_rng(0)
    for k in (1, 2):
        _progress(tmp_path / "ex" / f"k{k}", rng.uniform(0, 1, (30, 2)))
    (tmp_path / "ex" / "k1" / "best").mkdir()
    (tmp_path / "ex" / "k1" / "best" / "metrics.json").write_text(
        '{"score": 0.4, "vdm2c": 0.55, "num_timesteps": 400}')
    out = tmp_path / "figs" / "ex.png"
    assert run_main(plot.main, [str(tmp_path / "ex"), "--out", str(out), "--smooth", "5"]) == 0
    assert "(2 runs, 60 training episodes)" in capsys.readouterr().out
    _png(out)
    from amot_mj.runtime.curves import read_validation

    steps, vdm2c = read_validation(tmp_path / "ex" / "k1")
    assert steps.tolist() == [400.0] and vdm2c.tolist() == [0.55]
    assert read_validation(tmp_path / "ex" / "k2") is None


def test_rolling_mean_smooths_and_keeps_the_length():
    from amot_mj.runtime.curves import rolling

    v = np.arange(10, dtype=float)
    r = rolling(v, 4)
    assert len(r) == 10 and r[0] == 0 and r[3] == pytest.approx(1.5) and r[-1] == 7.5
    assert rolling(v[:2], 4).tolist() == [0.0, 0.5]


@pytest.mark.parametrize("make, says", [
    (lambda t: t / "gone", "run folder {t}/gone does not exist; give a run folder written by"),
    (lambda t: (t / "f.txt").write_text("x") and t / "f.txt", "is a file, not a run folder"),
    (lambda t: (t / "empty").mkdir() or t / "empty", "holds no progress.csv (nor do its "
                                                      "subfolders)"),
    (lambda t: _progress(t / "new", []) or t / "new", "no training episode has ended yet"),
    (lambda t: (t / "bad").mkdir() or (t / "bad" / "progress.csv").write_text("a,b\n1,2\n")
     and t / "bad", "progress log"),
])
def test_what_is_not_a_plottable_run_is_refused_in_one_line(tmp_path, capsys, make, says):
    folder = make(tmp_path)
    assert run_main(plot.main, [str(folder)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and says.format(t=tmp_path) in err, err
    assert not any(tmp_path.rglob("*.png"))
