"""The built docs site as a reader sees it: no reStructuredText markup in its text, no build
helper published, wide tables in a scrolling box, signatures with their annotations, the
public entry points' parameters documented; and, in headless Chromium, the index and results
pages open with the headline table.

Chromium comes from the system's packages (``apt-get install chromium``, which ``.ci/run``
does). Without it the screenshot test is skipped on a workstation and fails in CI (``CI`` set).
"""

import importlib
import inspect
import json
import os
import re
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SKIPPED = ("code", "pre", "script", "style")  # text inside these is code, not prose
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--hide-scrollbars")

# The public entry points: each documents every parameter (Args) and what it returns.
ENTRY_POINTS = (
    "amot_mj.config.load_config", "amot_mj.config.from_dict", "amot_mj.config.from_json",
    "amot_mj.config.Config.replace", "amot_mj.policies.registry.make_policy",
    "amot_mj.envs.multi_camera.MultiCameraEnv", "amot_mj.envs.multi_camera.MultiCameraEnv.reset",
    "amot_mj.envs.multi_camera.MultiCameraEnv.step",
    "amot_mj.envs.multi_camera.MultiCameraEnv.step_array",
    "amot_mj.envs.executor.ExecutorEnv", "amot_mj.envs.executor.ExecutorEnv.reset",
    "amot_mj.envs.executor.ExecutorEnv.step", "amot_mj.envs.coordinator.CoordinatorEnv",
    "amot_mj.envs.coordinator.CoordinatorEnv.reset", "amot_mj.envs.coordinator.CoordinatorEnv.step",
    "amot_mj.sim.world.World", "amot_mj.sim.world.World.join", "amot_mj.sim.world.World.reset",
    "amot_mj.sim.world.World.step", "amot_mj.sim.world.World.observe",
    "amot_mj.evaluate.run_episode", "amot_mj.evaluate.evaluate",
    "amot_mj.render.recording.load_recording", "amot_mj.trainers.run",
    "amot_mj.trainers.run_executor", "amot_mj.trainers.run_coordinator",
    "amot_mj.trainers.run_marl", "amot_mj.sweep.load_sweep", "amot_mj.report.report",
    "amot_mj.report.figure", "amot_mj.report.profile",
)


class _Text(HTMLParser):
    """The text of a page outside code, with the lines where '::' or '``' appear in it."""

    def __init__(self):
        super().__init__()
        self.depth, self.hits = 0, []

    def handle_starttag(self, tag, attrs):
        self.depth += tag in SKIPPED

    def handle_endtag(self, tag):
        self.depth -= tag in SKIPPED

    def handle_data(self, data):
        if not self.depth and ("::" in data or "``" in data):
            self.hits.append(" ".join(data.split())[:120])


def rest_markup(html: str) -> list[str]:
    parser = _Text()
    parser.feed(html)
    return parser.hits


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    run = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f",
                          str(ROOT / "mkdocs.yml"), "-d", str(out)],
                         capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    return out


def test_the_check_finds_rest_markup_outside_code_only():
    assert rest_markup("<p>An example::</p><pre><code>a::b ``c``</code></pre>") == [
        "An example::"]
    assert rest_markup("<p>a ``literal``</p>") == ["a ``literal``"]
    assert rest_markup("<p>A <code>Foo::bar</code> and a: b</p>") == []


def test_no_rest_markup_reaches_the_rendered_text(site):
    hits = {str(f.relative_to(site)): h for f in sorted(site.rglob("*.html"))
            if (h := rest_markup(f.read_text()))}
    assert not hits, hits


def test_the_build_helpers_are_not_published(site):
    assert (ROOT / "docs" / "hooks.py").is_file()  # the hook still runs from there
    assert not list(site.rglob("*.py"))


def test_wide_tables_scroll_inside_their_own_box(site):
    css = (site / "stylesheets" / "extra.css").read_text()
    rule = re.search(r"\.md-typeset table:not\(\[class\]\)\s*\{([^}]*)\}", css)
    assert rule and "overflow-x: auto" in rule[1] and "display: block" in rule[1]
    for page in ("index.html", "results/index.html", "api/index.html"):
        assert "stylesheets/extra.css" in (site / page).read_text(), page


def test_the_reference_shows_annotations_and_parameters(site):
    api = (site / "api" / "index.html").read_text()
    text = re.sub(r"<[^>]+>", "", api).replace("&gt;", ">")
    assert "load_config(preset: str | Path = 'n4m5', **overrides: Any) -> Config" in text
    pages = api + (site / "environments" / "index.html").read_text()
    for dotted in ENTRY_POINTS:  # its block, up to the next heading, has a parameter table
        start = pages.index(f'id="{dotted}"')
        end = pages.find('class="doc doc-heading"', pages.index(">", start))
        block = pages[start:end if end > 0 else None]
        assert 'doc-section-title">Parameters:' in block, dotted


def _resolve(dotted: str):
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ModuleNotFoundError:
            continue
        for name in parts[i:]:
            obj = getattr(obj, name)
        return obj
    raise ImportError(dotted)


@pytest.mark.parametrize("dotted", ENTRY_POINTS)
def test_an_entry_point_documents_every_parameter_and_its_return(dotted):
    from griffe import Docstring

    obj = _resolve(dotted)
    sections = {s.kind.value: s for s in Docstring(inspect.getdoc(obj) or "").parse("google")}
    func = obj.__init__ if inspect.isclass(obj) else obj
    params = [p for p in inspect.signature(func).parameters if p not in ("self", "cls")]
    documented = [p.name.lstrip("*") for p in sections["parameters"].value] if (
        "parameters" in sections) else []
    assert documented == params, f"{dotted}: Args {documented}, signature {params}"
    returns = inspect.signature(func).return_annotation
    if not inspect.isclass(obj) and returns not in (None, "None"):
        assert "returns" in sections, f"{dotted} has no Returns section"


def _chromium() -> str | None:
    return next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome")
                 if shutil.which(n)), None)


def _render(browser: str, url: str, png: Path, profile: Path) -> str:
    """The page's DOM after its scripts ran; a screenshot of it at 1400 x 2400 px to ``png``."""
    flags = [browser, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "--window-size=1400,2400"]
    shot = subprocess.run([*flags, f"--screenshot={png}", url], capture_output=True, text=True,
                          timeout=120)
    assert png.is_file(), shot.stderr[-2000:]
    dom = subprocess.run([*flags, "--dump-dom", url], capture_output=True, text=True,
                         timeout=120)
    assert dom.returncode == 0, dom.stderr[-2000:]
    return dom.stdout


def test_the_pages_open_with_the_headline_table_in_chromium(site, tmp_path):
    browser = _chromium()
    if browser is None:
        assert not os.environ.get("CI"), "chromium is missing in CI (.ci/run installs it)"
        pytest.skip("no chromium on this machine (apt-get install chromium)")
    import imageio.v3 as iio

    means = json.loads((ROOT / "results" / "table1" / "table1.json").read_text())[
        "mean_over_presets"]
    shots = Path(os.environ.get("AMOT_MJ_SHOTS", tmp_path))
    shots.mkdir(parents=True, exist_ok=True)
    for page in ("index", "results"):
        html = site / ("index.html" if page == "index" else f"{page}/index.html")
        dom = _render(browser, html.as_uri(), shots / f"{page}.png", tmp_path / f"profile-{page}")
        assert "md-typeset" in dom and "<table" in dom, page  # the theme's scripts ran
        first = dom[dom.index("<table"):dom.index("</table>")]  # the page's first table
        text = " ".join(re.sub(r"<[^>]+>", " ", first).split())
        for method in ("Greedy", "MAPPO", "Ours (HRL)", "Oracle (ceiling)"):
            assert method in text, (page, method)
        for key in ("hrl", "mappo", "oracle"):
            assert f"{means[key]:.2f}" in text, (page, key)  # the mean row of Table I
        img = iio.imread(shots / f"{page}.png")
        assert img.shape[:2] == (2400, 1400), img.shape
        pixels = img[..., :3].reshape(-1, 3)
        assert len(np.unique(pixels[::97], axis=0)) > 16, page  # not one colour: a page drawn
