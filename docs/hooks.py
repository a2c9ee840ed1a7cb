"""MkDocs hook: the figures the pages show live beside their data (videos/, results/), not in
docs/; they are added to the site from there, so no copy can fall out of date. The changelog is
the top-level CHANGELOG.md, shown as a page."""

from __future__ import annotations

from pathlib import Path

from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ("videos/*.png", "videos/*.mp4", "results/table1/*.png", "results/table1_earlier/*.png", "results/occluders/*.png",
           "results/reconstruction/*.png", "results/bench_train/*.png", "results/maddpg_diagnosis/*.png")


def on_files(files, config):
    """Add the figures and the changelog page to the site's files."""
    for pattern in FIGURES:
        for path in sorted(ROOT.glob(pattern)):
            files.append(File(str(path.relative_to(ROOT)), src_dir=str(ROOT),
                              dest_dir=config["site_dir"],
                              use_directory_urls=config["use_directory_urls"]))
    files.append(File.generated(config, "changelog.md",
                                content=(ROOT / "CHANGELOG.md").read_text()))
    return files
