"""YAML through one safe loader: ``yaml.safe_load`` that first refuses alias bombs and deep nesting."""

from __future__ import annotations

from pathlib import Path

import yaml

from testbed.errors import ScenarioError

# YAML documents are refused past these (a scenario is a few levels deep and needs no large
# aliases): a "billion laughs" alias bomb of a few hundred bytes expands to gigabytes when the
# loaded data is copied, and a document nested thousands deep overflows the recursive parser
MAX_YAML_ALIAS_NODES = 10_000   # nodes that aliases may add to a document, expanded
MAX_YAML_DEPTH = 32


class YAMLLimitError(yaml.YAMLError):
    """A YAML document refused before it is built: aliases that expand too far, or nesting too deep."""


def read_yaml_file(path: str | Path, label: str):
    """The data of the YAML file at ``path`` (``safe_load_yaml``; None for an empty document). A file
    that cannot be read or parsed is one ``ScenarioError`` with ``label`` as its source: ``(file)``
    with the reason, or ``(yaml)`` with the line and column of the problem."""
    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError("(file)", f"cannot read: {exc}", label) from None
    try:
        return safe_load_yaml(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ScenarioError("(yaml)", f"{where}{problem}", label) from None


def safe_load_yaml(text: str):
    """``yaml.safe_load`` that first refuses alias bombs and deep nesting (``YAMLLimitError``).

    The document is composed into its node graph (aliases are shared nodes there, nothing is
    expanded yet), the graph's expanded size and depth are counted without recursion, and
    only then are the Python objects constructed.
    """
    # libyaml's parser (when PyYAML has it) is fast; the pure-Python scanner takes seconds on a
    # few thousand open brackets
    loader_class = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    _check_event_depth(loader_class, text)
    loader = loader_class(text)
    try:
        try:
            node = loader.get_single_node()
        except RecursionError:
            raise YAMLLimitError(f"nested too deeply (a scenario is at most {MAX_YAML_DEPTH} levels deep)") from None
        if node is None:
            return None
        _check_node_graph(node)
        try:
            return loader.construct_document(node)
        except ValueError as exc:   # PyYAML's constructors: an integer of more than 4300 digits (Python's
            # limit on int from text), a date that does not exist (2024-13-01)
            raise yaml.constructor.ConstructorError(problem=f"cannot read a value: {str(exc).split(';')[0]}") from None
    finally:
        loader.dispose()


def _check_event_depth(loader_class, text: str) -> None:
    """Refuse nesting deeper than MAX_YAML_DEPTH from the parser's flat event stream, before any
    node is composed: PyYAML's C composer recurses once per level and, with a libyaml that sets
    no nesting limit of its own, a document of 100,000 open brackets overflows the C stack and
    kills the process (a segmentation fault, not an exception)."""
    loader = loader_class(text)
    opening, closing = (yaml.SequenceStartEvent, yaml.MappingStartEvent), (yaml.SequenceEndEvent, yaml.MappingEndEvent)
    depth = 0
    try:
        while (event := loader.get_event()) is not None:
            if isinstance(event, opening):
                depth += 1
                if depth > MAX_YAML_DEPTH:
                    raise YAMLLimitError(f"nested more than {MAX_YAML_DEPTH} levels deep")
            elif isinstance(event, closing):
                depth -= 1
    except RecursionError:
        raise YAMLLimitError(f"nested too deeply (a scenario is at most {MAX_YAML_DEPTH} levels deep)") from None
    finally:
        loader.dispose()


def _check_node_graph(root) -> None:
    """Refuse a composed YAML node graph whose expansion adds more than MAX_YAML_ALIAS_NODES
    nodes, that is deeper than MAX_YAML_DEPTH, or that refers to itself."""
    size: dict[int, int] = {}    # id(node) → nodes in its expansion
    depth: dict[int, int] = {}
    stack = [(root, False)]
    active: set[int] = set()
    while stack:
        node, done = stack.pop()
        key = id(node)
        children = ([c for pair in node.value for c in pair] if isinstance(node, yaml.MappingNode)
                    else node.value if isinstance(node, yaml.SequenceNode) else [])
        if done:
            active.discard(key)
            size[key] = 1 + sum(size[id(c)] for c in children)
            depth[key] = 1 + max((depth[id(c)] for c in children), default=0)
            if depth[key] > MAX_YAML_DEPTH:
                raise YAMLLimitError(f"nested more than {MAX_YAML_DEPTH} levels deep")
            continue
        if key in size:
            continue
        if key in active:
            raise YAMLLimitError("an alias refers to the node that contains it (a recursive structure)")
        active.add(key)
        stack.append((node, True))
        stack.extend((c, False) for c in children if id(c) not in size)
        if len(active) > MAX_YAML_DEPTH:
            raise YAMLLimitError(f"nested more than {MAX_YAML_DEPTH} levels deep")
    added = size[id(root)] - len(size)
    if added > MAX_YAML_ALIAS_NODES:
        raise YAMLLimitError(f"aliases expand to {size[id(root)]:,} nodes from {len(size):,} written (at most "
                             f"{MAX_YAML_ALIAS_NODES:,} more allowed); write the values out instead")
