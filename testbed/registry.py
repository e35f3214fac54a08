"""The map from a scenario's ``type:`` names to factories, and the facts a factory may ask for.

A plug-in section of a scenario is Drake-style tagged: ``type`` names the factory, the other keys
are its keyword parameters::

    tracker: {type: paper, gamma: 2.0, k: 3.0}          # built in (Algorithm III.1), the default
    tracker: {type: kanayama, k_x: 1.0}                  # a built-in baseline
    tracker: {type: my_lab.trackers:make, gain: 1.5}     # a user's own: see factory_for

A factory is any callable. Its keyword parameters, with their annotations and defaults, are the
section's schema (what ``validate``, ``show``, ``--set tracker.gain=2``, ``--grid
tracker.type=paper,kanayama`` and the README's field table know). Annotations that are checked:
``float``, ``int``, ``bool``, ``str``, ``tuple`` (a list of numbers), ``Optional[...]`` of those,
optionally wrapped as ``Annotated[float, Param(doc=..., unit=..., check="positive")]``; other
annotations take the YAML value as it is. A keyword-only parameter ``context`` receives the
run's facts (``Context``). Built-in names are ``BUILTINS`` below ("module:attr" strings, imported
only when used), plus whatever ``register`` added.

What a scenario may name is what the user chose to trust (a scenario file is shared like a data
set, and importing a module runs it): a plug-in an installed package registered in the
entry-point group ``formation_testbed.plugins``, or a module of the user's own code — lying in
the working directory, the scenario file's directory or a ``PYTHONPATH`` entry, and not in the
standard library or the installed packages. Anything else is refused before it is imported
(``untrusted``): ``os:system`` is never called, ``antigravity`` never imported.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import importlib
import inspect
import os
import sys
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from testbed.errors import ScenarioError

# the kinds of plug-in section, and the type each takes when the scenario names none
DEFAULT_TYPES = {"coordinator": "paper", "tracker": "paper", "safety": "none"}

BUILTINS: dict[str, dict[str, str]] = {
    "coordinator": {
        "paper": "testbed.factories:paper_coordinator",
        "leader_follower": "testbed.factories:leader_follower_coordinator",
    },
    "tracker": {
        "paper": "testbed.factories:paper_tracker",
        "kanayama": "testbed.factories:kanayama_tracker",
        "proportional": "testbed.factories:proportional_tracker",
    },
    "safety": {
        "none": "testbed.factories:no_safety",
        "barrier": "testbed.factories:barrier",
    },
}

# what the loop calls on each kind's object (controllers.protocols)
REQUIRED_METHODS = {
    "coordinator": ("tracking_errors", "reference", "advance", "positions"),
    "tracker": ("command",),
    "safety": ("filter",),
}

_registered: dict[str, dict[str, Callable]] = {kind: {} for kind in DEFAULT_TYPES}


@dataclass(frozen=True)
class Param:
    """Metadata of a factory parameter, for ``Annotated[float, Param(...)]``: the README's field
    table, and a check the loader applies (``""`` | ``"positive"`` | ``"nonnegative"`` | ``"integer≥1"``)."""

    doc: str = ""
    unit: str = ""
    check: str = ""
    choices: tuple = ()
    shape: tuple | None = None


@dataclass(frozen=True)
class Context:
    """The run's facts, handed to a factory that declares a keyword-only ``context`` parameter.

    num_robots; control_dt (s); max_speed (m/s) and max_turn_rate (rad/s), the robots' limits
    the testbed saturates to; robot_radius (m, the body's rim); obstacles, a tuple of round
    obstacles (x_m, y_m, radius_m); boxes, a tuple of box obstacles (x_m, y_m, length_x_m, length_y_m,
    yaw_rad); rng, the run's one random generator; payload_mode (carry |
    push | none). For coordinators also: formation (controllers.FormationConstraint), path
    (controllers.ReferencePath), frame (translating | path), offsets (m, 2) the formation-frame
    slots, initial_offsets (m, 2) the virtual vehicles at t = 0, start_pose (m, 3) x, y, heading
    rad of the robots.
    """

    num_robots: int
    control_dt: float
    max_speed: float
    max_turn_rate: float
    robot_radius: float
    obstacles: tuple
    rng: np.random.Generator
    payload_mode: str = "none"
    formation: Any = None
    path: Any = None
    frame: str = "translating"
    offsets: Any = None
    initial_offsets: Any = None
    start_pose: Any = None
    boxes: tuple = ()


def register(kind: str, name: str):
    """Decorator: make ``factory`` available as ``type: name`` in the ``kind`` section."""
    if kind not in DEFAULT_TYPES:
        raise ValueError(f"kind must be one of {', '.join(DEFAULT_TYPES)}, got {kind!r}")

    def decorate(factory):
        _registered[kind][name] = factory
        return factory

    return decorate


def builtin_names(kind: str) -> list[str]:
    return sorted({*BUILTINS[kind], *_registered[kind]})


def factory_for(kind: str, type_name: str, field: str | None = None) -> Callable:
    """The factory ``type_name`` names in a ``kind`` section: a built-in name, the name of a
    registered plug-in (entry-point group ``formation_testbed.plugins``) or "module:attr" of a
    module the user trusts (``trusted_module``; refused before it is imported otherwise)."""
    field = field or f"{kind}.type"
    if not isinstance(type_name, str) or not type_name:
        raise ScenarioError(field, f"must be a built-in name or 'package.module:factory', got {type_name!r}")
    if type_name in _registered[kind]:
        return _registered[kind][type_name]
    registered = entry_point_plugins()
    if ":" not in type_name:
        if type_name in registered:
            return _import(registered[type_name], field)
        if type_name not in BUILTINS[kind]:
            names = builtin_names(kind)
            hint = difflib.get_close_matches(type_name, names, n=1)
            extra = f" (did you mean {hint[0]!r}?)" if hint else ""
            raise ScenarioError(field, f"unknown {kind} type {type_name!r}{extra}; built in: {', '.join(names)}, "
                                "or 'package.module:factory' for your own")
        return _import(BUILTINS[kind][type_name], field)
    if type_name not in registered.values():
        module_name = type_name.partition(":")[0]
        refusal = untrusted(module_name)
        if refusal:
            raise ScenarioError(field, f"{type_name!r} refused: {refusal}")
    return _import(type_name, field)


ENTRY_POINT_GROUP = "formation_testbed.plugins"
SCENARIO_DIRS_ENV = "FORMATION_TESTBED_SCENARIO_DIRS"   # the trusted scenario directories, for worker processes


def entry_point_plugins() -> dict[str, str]:
    """The plug-ins installed packages registered: entry-point name → "module:attr" (group
    ``formation_testbed.plugins``). A scenario names one by either."""
    return dict(_entry_points(tuple(sys.path)))


@functools.lru_cache(maxsize=8)
def _entry_points(path: tuple) -> tuple:   # per sys.path: reading every package's metadata takes ms
    from importlib.metadata import entry_points

    return tuple((ep.name, ep.value) for ep in entry_points(group=ENTRY_POINT_GROUP))


def trust_scenario_directory(directory) -> None:
    """Trust the modules in the directory of a scenario file the user opened (as their own code),
    in this process and the worker processes it starts."""
    directory = os.path.abspath(directory)
    known = os.environ.get(SCENARIO_DIRS_ENV, "")
    if directory not in known.split(os.pathsep):
        os.environ[SCENARIO_DIRS_ENV] = os.pathsep.join(filter(None, [known, directory]))


def trusted_directories() -> list[str]:
    """Where the user's own code lies: the working directory, the directories of the scenario
    files opened (``trust_scenario_directory``) and the ``PYTHONPATH`` entries (an empty entry
    is the working directory, as for Python)."""
    found = [os.getcwd()]
    found += [p for p in os.environ.get(SCENARIO_DIRS_ENV, "").split(os.pathsep) if p]
    pythonpath = os.environ.get("PYTHONPATH", "")
    if pythonpath:
        found += [os.path.abspath(p or os.curdir) for p in pythonpath.split(os.pathsep)]
    return list(dict.fromkeys(found))


@functools.lru_cache(maxsize=None)
def _installed_roots() -> tuple[Path, ...]:
    """The standard library's, the installed packages' and their scripts' directories (this
    environment's and the base interpreter's; a console script is a program's ``__main__``): code there is trusted only through an entry point, even under the
    working directory (a ``.venv`` inside the checkout)."""
    import site
    import sysconfig

    roots = set()
    for config in (None, {"base": sys.base_prefix, "platbase": sys.base_exec_prefix,
                          "installed_base": sys.base_prefix, "installed_platbase": sys.base_exec_prefix}):
        paths = sysconfig.get_paths(vars=config)
        roots |= {paths[k] for k in ("stdlib", "platstdlib", "purelib", "platlib", "scripts") if k in paths}
    roots |= set(getattr(site, "getsitepackages", list)())
    if site.ENABLE_USER_SITE and getattr(site, "getusersitepackages", None):
        roots.add(site.getusersitepackages())
    return tuple(Path(r).resolve() for r in roots)


def _within(path: str, roots) -> bool:
    resolved = Path(path).resolve()
    return any(resolved.is_relative_to(root) for root in roots)


def untrusted(module_name: str) -> str | None:
    """Why importing ``module_name`` for a scenario is refused, or None when it is the user's own
    code: its top-level module or package lies (wholly) in a trusted directory
    (``trusted_directories``) and not in the standard library or an installed package
    (``_installed_roots``). Decided without importing anything (importing is running code): the
    top-level name is looked up with the path finders, which read directories only, and a
    submodule of a trusted package is the user's too."""
    import importlib.machinery
    import importlib.util

    top = module_name.split(".")[0]
    if not top.isidentifier():
        return None   # not a module name at all: the import says so
    loaded = sys.modules.get(top)
    if loaded is not None:   # the import hands back this object as it is: judged by where it came from
        spec = getattr(loaded, "__spec__", None)
        if spec is None:   # the running program's __main__, a module made in code: by its file, if any
            origin = getattr(loaded, "__file__", None)
            return None if isinstance(origin, str) and _places_are_users([origin]) else _what(top, loaded=True)
        return None if _spec_is_users(spec) else _what(top)
    try:
        spec = importlib.util.find_spec(top)
    except (ImportError, ValueError):
        spec = None
    if spec is None:
        # not importable as things stand: the user's own module if a trusted directory has it
        # (the import then looks there, see _import_module)
        trusted = importlib.machinery.PathFinder.find_spec(top, trusted_directories())
        return None if trusted is None or _spec_is_users(trusted) else _what(top)
    return None if _spec_is_users(spec) else _what(top)


def _spec_is_users(spec) -> bool:
    if spec.origin in (None, "namespace") and spec.submodule_search_locations:
        places = list(spec.submodule_search_locations)      # a namespace package: every portion
    elif spec.has_location and spec.origin:
        places = [spec.origin]
    else:
        return False   # built into the interpreter, frozen
    return _places_are_users(places)


def _places_are_users(places) -> bool:
    trusted, installed = [Path(d).resolve() for d in trusted_directories()], _installed_roots()
    return all(_within(p, trusted) and not _within(p, installed) for p in places)


def _what(top: str, *, loaded: bool = False) -> str:
    if top in sys.stdlib_module_names or top in sys.builtin_module_names:
        where = "in the standard library"
    elif loaded:
        where = ("loaded from no file of the working directory, the scenario's directory or PYTHONPATH "
                 "(a program's __main__, a module made in code)")
    else:
        where = "not in the working directory, the scenario's directory or PYTHONPATH (or is an installed package)"
    return (f"module {top!r} is {where}; a scenario may name only your own code or a plug-in an installed "
            f"package registered (entry points {ENTRY_POINT_GROUP!r}), see docs/security.md")


def _import(target: str, field: str) -> Callable:
    module_name, _, attr = target.partition(":")
    if not module_name or not attr:
        raise ScenarioError(field, f"{target!r}: expected 'package.module:factory'")
    try:
        module = _import_module(module_name)
    except ModuleNotFoundError as exc:
        missing = exc.name or module_name
        raise ScenarioError(field, f"cannot import {module_name!r}: no module named {missing!r} (is it on sys.path / "
                            "PYTHONPATH?)") from None
    except Exception as exc:  # the user's module raised while importing: their bug, one line
        raise ScenarioError(field, f"importing {module_name!r} raised {type(exc).__name__}: {exc}") from None
    obj = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ScenarioError(field, f"module {module_name!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise ScenarioError(field, f"{target!r} is not callable (a factory is a function or class)")
    return obj


def _import_module(name: str):
    """``importlib.import_module``, also looking in the trusted directories (the working
    directory, as ``python -m`` does, and the scenario's): a researcher's ``my_lab/trackers.py``
    next to where they run ``formation-testbed`` or next to the scenario file."""
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name is None or not name.startswith(exc.name.split(".")[0]):
            raise
        on_path = {os.path.abspath(p or os.curdir) for p in sys.path}
        added = [d for d in trusted_directories() if d not in on_path and os.path.isdir(d)]
        if not added:
            raise
        sys.path.extend(added)   # last, so they never shadow an installed package; kept for the
        return importlib.import_module(name)   # module's own later imports of its siblings


@dataclass(frozen=True)
class Parameter:
    name: str
    annotation: Any            # the type to check against (Annotated stripped), or None for any
    default: Any               # dataclasses.MISSING when required
    meta: Param


@dataclass(frozen=True)
class Schema:
    parameters: dict[str, Parameter]
    takes_context: bool


def schema(factory: Callable) -> Schema:
    """The keyword parameters of ``factory`` (without ``context``) and whether it takes ``context``."""
    try:
        signature = inspect.signature(factory)
    except (TypeError, ValueError):
        return Schema({}, False)
    try:
        hints = typing.get_type_hints(factory.__init__ if inspect.isclass(factory) else factory, include_extras=True)
    except Exception:  # unresolved string annotations: check nothing rather than fail
        hints = {}
    params: dict[str, Parameter] = {}
    takes_context = False
    for p in signature.parameters.values():
        if p.name == "context":
            takes_context = True
            continue
        if p.kind not in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY):
            continue
        hint = hints.get(p.name, p.annotation if p.annotation is not p.empty else None)
        meta = Param()
        if typing.get_origin(hint) is typing.Annotated:
            args = typing.get_args(hint)
            hint = args[0]
            meta = next((a for a in args[1:] if isinstance(a, Param)), meta)
        if isinstance(hint, str):
            hint = None
        default = dataclasses.MISSING if p.default is p.empty else p.default
        params[p.name] = Parameter(p.name, hint, default, meta)
    return Schema(params, takes_context)


def build(kind: str, section, context: Context):
    """The object of a scenario section (``testbed.scenario.Section``): the factory called with the
    section's parameters (and ``context`` when it asks), checked against what the loop calls."""
    factory = factory_for(kind, section.type)
    spec = schema(factory)
    kwargs = dict(section.params)
    if spec.takes_context:
        kwargs["context"] = context
    try:
        obj = factory(**kwargs)
    except ScenarioError:
        raise
    except Exception as exc:   # a factory refusing its parameters, or failing: one line naming the field
        raise _factory_error(kind, section.type, spec, exc) from None
    missing = [name for name in REQUIRED_METHODS[kind] if not callable(getattr(obj, name, None))]
    if obj is not None and missing:
        raise ScenarioError(f"{kind}.type", f"{section.type!r} made a {type(obj).__name__}, which has no "
                            f"{', '.join(m + '()' for m in missing)}: see controllers.protocols")
    if obj is None and kind != "safety":
        raise ScenarioError(f"{kind}.type", f"{section.type!r} returned None")
    return obj


def _factory_error(kind: str, type_name: str, spec: Schema, exc: Exception) -> ScenarioError:
    text = " ".join(str(exc).split()) or type(exc).__name__
    for name in sorted(spec.parameters, key=len, reverse=True):
        if text.startswith(name + " ") or text.startswith(name + ":"):
            return ScenarioError(f"{kind}.{name}", text[len(name):].lstrip(" :"))
    what = "" if isinstance(exc, (ValueError, TypeError)) else f"{type(exc).__name__}: "
    return ScenarioError(kind, f"{type_name}: {what}{text}")
