"""MkDocs hook (mkdocs.yml ``hooks:``): the pages under docs/ that mkdocs.yml's nav does not name join
it under "Topics", so a topic page written beside the others (docs/ros2.md, docs/cameras/index.md, ...)
is on the site without an edit of mkdocs.yml."""

from __future__ import annotations

from pathlib import Path


def _named(nav) -> set[str]:
    names = set()
    for entry in nav or []:
        value = next(iter(entry.values())) if isinstance(entry, dict) else entry
        if isinstance(value, list):
            names |= _named(value)
        elif isinstance(value, str):
            names.add(value)
    return names


def _title(page: Path) -> str:
    for line in page.read_text(encoding="utf-8").splitlines():
        if line.startswith("# "):
            return line[2:].strip()
    return page.stem.replace("-", " ").capitalize()


def on_config(config):
    docs = Path(config["docs_dir"])
    named = _named(config["nav"])
    topics = [{_title(page): page.relative_to(docs).as_posix()}
              for page in sorted(docs.rglob("*.md")) if page.relative_to(docs).as_posix() not in named]
    if topics:
        config["nav"].append({"Topics": topics})
    return config
