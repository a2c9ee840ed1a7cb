#!/usr/bin/env python
"""Seconds to convert a recording to a Rerun .rrd, and the file sizes with and without images.

Records one episode (default: the hierarchy on n6m6-occ, 300 steps), saves it as a recording,
then times the conversion ``load_recording`` + `amot_mj.render.rerun.write_rrd` without images
(``--repeats`` times, the fastest and the median printed) and once with ``--images``. Nothing is
asserted: the figures are printed (the README quotes them).
"""

from __future__ import annotations

import json
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from amot_mj.cli import arg, check_range, parse, run_main
from amot_mj.text import plural


@dataclass
class Args:
    """Time the .rrd conversion of a recording; print seconds and file sizes."""

    method: str = arg("hrl", "method to record")
    preset: str = arg("n6m6-occ", "preset to record on")
    seed: int = arg(1_000_000, "episode seed")
    steps: int = arg(300, "episode length (control steps)")
    repeats: int = arg(5, "timings of the conversion without images")
    images: bool = arg(True, "also convert once with --images and report its size and time")
    json: bool = arg(False, "print one JSON object instead of lines")


def main(argv=None) -> dict:
    a = parse(Args, argv)
    check_range("steps", a.steps, 1, 10 ** 6)
    check_range("repeats", a.repeats, 1, 1000)
    from amot_mj.config import load_config
    from amot_mj.render.recording import load_recording, record_rollout
    from amot_mj.render.rerun import RERUN_VERSION, import_rerun, write_rrd

    import_rerun()
    cfg = load_config(a.preset, episode_steps=a.steps)
    with tempfile.TemporaryDirectory() as d:
        npz = record_rollout(cfg, a.method, a.seed).save(Path(d) / "rec.npz")
        times = []
        for k in range(a.repeats):
            t0 = time.perf_counter()
            st = write_rrd(load_recording(npz), Path(d) / f"plain{k}.rrd")
            times.append(time.perf_counter() - t0)
        out = {"rerun_sdk": RERUN_VERSION, "method": a.method, "preset": cfg.name,
               "steps": a.steps, "cameras": cfg.n_cameras, "targets": cfg.n_targets,
               "convert_s_min": min(times), "convert_s_median": statistics.median(times),
               "bytes": st["bytes"], "npz_bytes": npz.stat().st_size}
        if a.images:
            t0 = time.perf_counter()
            st = write_rrd(load_recording(npz), Path(d) / "images.rrd", images=True)
            out.update(images_convert_s=time.perf_counter() - t0, images_bytes=st["bytes"])
    if a.json:
        print(json.dumps(out))
    else:
        print(f"{a.method} on {cfg.name}, {plural(a.steps, 'step')}, "
              f"{plural(cfg.n_cameras, 'camera')}, {plural(cfg.n_targets, 'target')} (rerun-sdk {RERUN_VERSION}); recording "
              f"{out['npz_bytes'] / 2 ** 20:.2f} MiB")
        print(f"  without images: {out['convert_s_min']:.2f} s (median {out['convert_s_median']:.2f}"
              f" s of {a.repeats}), {out['bytes'] / 2 ** 20:.2f} MiB")
        if a.images:
            print(f"  with images:    {out['images_convert_s']:.2f} s, "
                  f"{out['images_bytes'] / 2 ** 20:.2f} MiB")
    return out


if __name__ == "__main__":
    sys.exit(run_main(main))
