"""MkDocs hooks of the documentation site (mkdocs.yml ``hooks:``).

- The front page is the repository's README.md, so that the two never disagree; its links are
  relative to the repository root and are rewritten to the site's pages.
- Pages link to files outside ``docs/`` (tests, benchmarks, sources: ``../tests/test_faults.py``),
  which the site does not hold. Those links are rendered as code naming the repository path. A link
  to a page of ``docs/`` that does not exist is left as it is, so ``mkdocs build --strict`` fails on it.
"""

import os
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LINK = re.compile(r"(!?)\[([^\]]*)\]\(([^)\s]+)\)")


def rewrite_links(markdown: str, source_dir: Path, page_dir: Path, docs_dir: Path) -> str:
    """Links of ``markdown`` (written in ``source_dir``) for a page that lives in ``page_dir``."""
    def sub(m):
        bang, text, target = m.groups()
        if re.match(r"^[a-z][a-z0-9+.-]*:|^#|^/", target):     # URL, anchor, absolute
            return m.group(0)
        path_part, _, fragment = target.partition("#")
        path = (source_dir / path_part).resolve()
        try:
            path.relative_to(docs_dir)
        except ValueError:                                   # outside docs/: not on the site
            if bang or not path.is_relative_to(ROOT):
                return m.group(0)
            repo_path = path.relative_to(ROOT).as_posix()
            return text if repo_path in text else f"{text} (`{repo_path}`)"
        new = os.path.relpath(path, page_dir).replace(os.sep, "/") + (f"#{fragment}" if fragment else "")
        return f"{bang}[{text}]({new})"
    return LINK.sub(sub, markdown)


def on_page_markdown(markdown, page, config, files):
    docs_dir = Path(config["docs_dir"]).resolve()
    page_dir = (docs_dir / page.file.src_uri).parent
    if page.file.src_uri == "index.md":
        return rewrite_links((ROOT / "README.md").read_text(encoding="utf-8"), ROOT, page_dir, docs_dir)
    return rewrite_links(markdown, page_dir, page_dir, docs_dir)
