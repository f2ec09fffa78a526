"""MkDocs hook (``hooks:`` in mkdocs.yml): links from a docs page to files of the repository outside
``docs/`` (source files, tests, benchmarks, pyproject.toml) are checked and written as plain text.

The site holds only ``docs/``, so such a link would lead nowhere there, and MkDocs' own check
cannot tell a moved source file from a good one. Here a link whose target exists in the checkout
becomes its text (in code format), and one whose target does not is a warning, which
``mkdocs build --strict`` turns into a failed build. Links between docs pages, to anchors and to
URLs are left to MkDocs. Code blocks and inline code are not touched.
"""

from __future__ import annotations

import re
from pathlib import Path

from mkdocs.plugins import get_plugin_logger

log = get_plugin_logger("repo_links")

_FENCE = re.compile(r"^(```|~~~).*?^\1[^\n]*$", re.M | re.S)
# inline code (left as written), or a link whose text may hold inline code
_CODE_OR_LINK = re.compile(r"(`[^`\n]+`)|(?<!!)\[((?:[^\]\n`]|`[^`\n]*`)+)\]\(([^)\s]+)\)")


def _outside_link(text: str, target: str, page_dir: Path, docs: Path, root: Path, page: str) -> str | None:
    """The text a link to a repository file outside docs/ becomes; None for any other link."""
    if "://" in target or target.startswith(("#", "mailto:", "/")):
        return None
    path = (page_dir / target.split("#", 1)[0]).resolve()
    if path.is_relative_to(docs):
        return None
    if not path.is_relative_to(root) or not path.exists():
        log.warning(f"{page}: the link '{target}' names no file of the repository")
        return text
    return text if text.startswith("`") else f"{text} (`{path.relative_to(root)}`)"


def on_page_markdown(markdown: str, page, config, files) -> str:
    """The page's Markdown with its links to repository files outside docs/ checked and unlinked."""
    docs = Path(config["docs_dir"]).resolve()
    root = docs.parent
    page_dir = (docs / page.file.src_path).parent

    def one(m: re.Match[str]) -> str:
        if m.group(1):
            return m.group(0)
        plain = _outside_link(m.group(2), m.group(3), page_dir, docs, root, page.file.src_path)
        return m.group(0) if plain is None else plain

    out, last = [], 0
    for fence in _FENCE.finditer(markdown):
        out.append(_CODE_OR_LINK.sub(one, markdown[last : fence.start()]))
        out.append(fence.group(0))
        last = fence.end()
    out.append(_CODE_OR_LINK.sub(one, markdown[last:]))
    return "".join(out)
