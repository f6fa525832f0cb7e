"""The documentation site (mkdocs.yml): builds with warnings as errors (a broken link, a missing page,
a docstring mkdocstrings cannot parse all fail it), and holds the README as its front page, the
guide pages and an API page for every public function and class of the package face.

Skipped, with the reason, when mkdocs and its plugins are not installed (pip install ".[docs]";
they are in the test extra).
"""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import coahrs

ROOT = Path(__file__).resolve().parents[1]

pytest.importorskip("mkdocs", reason='mkdocs not installed (pip install ".[docs]")')
pytest.importorskip("material", reason='mkdocs-material not installed (pip install ".[docs]")')
pytest.importorskip("mkdocstrings_handlers.python", reason='mkdocstrings[python] not installed (pip install ".[docs]")')


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    r = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
                       cwd=ROOT, capture_output=True, text=True, timeout=600, env=env)
    assert r.returncode == 0, f"mkdocs build --strict failed:\n{r.stdout[-3000:]}\n{r.stderr[-6000:]}"
    return out


def test_front_page_is_the_readme(site):
    html = (site / "index.html").read_text(encoding="utf-8")
    first_heading = re.search(r"^## (.+)$", (ROOT / "README.md").read_text(encoding="utf-8"), re.M).group(1)
    assert first_heading in html
    assert 'href="docs/' not in html              # README links into docs/ point at the site's pages


def test_every_public_name_of_the_package_face_has_an_api_entry(site):
    html = (site / "reference" / "coahrs" / "index.html").read_text(encoding="utf-8")
    missing = [name for name in coahrs.__all__ if not name.startswith("FLAG_") and f'id="coahrs.{name}"' not in html]
    assert not missing, f"no API entry on reference/coahrs/ for {missing}"


def test_guide_pages_are_there(site):
    for page in ("algorithm", "conventions", "robustness", "architecture", "tuning", "calibration", "motion"):
        assert (site / page / "index.html").is_file(), page
