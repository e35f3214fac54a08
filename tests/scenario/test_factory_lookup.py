"""How ``registry.factory_for`` finds the factory a ``type:`` names, in-process: each refusal's field
and whole message line, the did-you-mean, the entry points of packages installed after the first
look-up, and which directories the import of a user's module puts on ``sys.path`` (the working
directory and the scenario's, once each, last, and only when the module is not found otherwise).
The CLI's side is tests/scenario/test_trusted_plugins.py; these are what mutation testing judges by."""

import importlib
import json
import os
import sys

import pytest

from testbed import factories, registry
from testbed.scenario import ScenarioError


@pytest.fixture
def clean(monkeypatch, tmp_path):
    """No PYTHONPATH or trusted scenario directories, no registered names, no installed plug-ins,
    ``sys.path`` restored afterwards, the working directory ``tmp_path/work``."""
    monkeypatch.delenv("PYTHONPATH", raising=False)
    monkeypatch.delenv(registry.SCENARIO_DIRS_ENV, raising=False)
    monkeypatch.setattr(registry, "_registered", {kind: {} for kind in registry.DEFAULT_TYPES})
    monkeypatch.setattr(registry, "entry_point_plugins", dict)
    monkeypatch.setattr(sys, "path", list(sys.path))
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    return work


@pytest.fixture
def forget(monkeypatch):
    """Module names the test imports, dropped from sys.modules afterwards."""
    names = []
    yield names.append
    for name in names:
        for loaded in [m for m in sys.modules if m == name or m.startswith(name + ".")]:
            sys.modules.pop(loaded)


def _refusal(kind, type_name, field=None):
    with pytest.raises(ScenarioError) as refused:
        registry.factory_for(kind, type_name, field)
    return refused.value.field_path, refused.value.message


def test_a_type_that_is_not_a_name_is_refused_naming_the_field(clean):
    for bad in (3, "", None, ["paper"]):
        assert _refusal("tracker", bad, "tracker.type") == (
            "tracker.type", f"must be a built-in name or 'package.module:factory', got {bad!r}"), bad
    assert _refusal("safety", 0.5)[0] == "safety.type"             # the kind's type field by default


def test_an_unknown_name_lists_the_built_in_ones_and_suggests_the_closest(clean):
    assert _refusal("tracker", "kanayma", "scenarios.2.tracker.type") == (
        "scenarios.2.tracker.type", "unknown tracker type 'kanayma' (did you mean 'kanayama'?); built in: kanayama, "
        "paper, proportional, or 'package.module:factory' for your own")
    assert _refusal("coordinator", "zzqx") == (                    # nothing close: no suggestion
        "coordinator.type", "unknown coordinator type 'zzqx'; built in: leader_follower, paper, "
        "or 'package.module:factory' for your own")
    registry.register("tracker", "pursuit")(factories.paper_tracker)   # registered names are offered too
    assert _refusal("tracker", "pursiut")[1] == (
        "unknown tracker type 'pursiut' (did you mean 'pursuit'?); built in: kanayama, paper, proportional, "
        "pursuit, or 'package.module:factory' for your own")


def test_a_built_in_or_an_entry_point_that_cannot_be_imported_names_the_field(clean, monkeypatch):
    monkeypatch.setitem(registry.BUILTINS, "tracker", {**registry.BUILTINS["tracker"], "gone": "testbed.factories:gone"})
    assert registry.factory_for("tracker", "paper") is factories.paper_tracker
    assert _refusal("tracker", "gone", "tracker.type") == (
        "tracker.type", "module 'testbed.factories' has no attribute 'gone'")
    monkeypatch.setattr(registry, "entry_point_plugins", lambda: {"their_law": "testbed.factories:kanayama_tracker",
                                                                 "their_gone": "testbed.factories:gone"})
    assert registry.factory_for("tracker", "their_law") is factories.kanayama_tracker
    assert _refusal("tracker", "their_gone", "runs.tracker.type") == (
        "runs.tracker.type", "module 'testbed.factories' has no attribute 'gone'")


def test_a_module_not_trusted_is_refused_before_import_unless_a_package_registered_it(clean, monkeypatch):
    for target, module in (("os:system", "os"), ("shutil:rmtree", "shutil"), ("os.path:join", "os")):
        assert _refusal("coordinator", target, "coordinator.type") == (
            "coordinator.type", f"{target!r} refused: {registry.untrusted(module)}")
        assert registry.untrusted(module).startswith(f"module {module!r} is in the standard library")
    assert "antigravity" not in sys.modules
    _refusal("tracker", "antigravity:main")
    assert "antigravity" not in sys.modules
    # registered by "module:attr": accepted by either name
    monkeypatch.setattr(registry, "entry_point_plugins", lambda: {"dumper": "json:dumps"})
    assert registry.factory_for("tracker", "json:dumps") is json.dumps
    assert registry.factory_for("tracker", "dumper") is json.dumps
    assert _refusal("tracker", "json:loads")[1].startswith("'json:loads' refused: module 'json' is in the standard")


def test_a_target_that_is_not_module_colon_callable_names_the_field(clean, forget):
    (clean / "zz_look_a.py").write_text("VALUE = 1\n\ndef make():\n    return VALUE\n")
    forget("zz_look_a")
    cases = [("zz_look_a:", "'zz_look_a:': expected 'package.module:factory'"),
             (":make", "':make': expected 'package.module:factory'"),
             ("zz_look_a:VALUE", "'zz_look_a:VALUE' is not callable (a factory is a function or class)")]
    for target, message in cases:
        assert _refusal("tracker", target, "tracker.type") == ("tracker.type", message)
    assert registry.factory_for("tracker", "zz_look_a:make")() == 1


def test_a_users_module_is_found_in_the_trusted_directories_added_once_each_and_last(clean, tmp_path, monkeypatch,
                                                                                    forget):
    lib, gone = tmp_path / "lib", tmp_path / "gone"
    lib.mkdir()
    sys.path.append(str(lib))                                      # a PYTHONPATH entry is on sys.path already
    clean.joinpath("zz_look_b.py").write_text("def make():\n    return 'b'\n")
    monkeypatch.setenv(registry.SCENARIO_DIRS_ENV, str(tmp_path / "study"))   # trusted, but not there: not added
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(lib), str(gone)]))
    before = list(sys.path)
    forget("zz_look_b")
    assert registry.factory_for("tracker", "zz_look_b:make")() == "b"
    assert sys.path == before + [str(clean)]                       # only the working directory, appended


def test_a_module_found_on_sys_path_adds_nothing_even_when_what_it_imports_is_missing(clean, tmp_path, monkeypatch,
                                                                                      forget):
    lib = tmp_path / "lib"
    lib.mkdir()
    lib.joinpath("zz_look_c.py").write_text("import zz_look_missing_dep\n")
    clean.joinpath("zz_look_missing_dep.py").write_text("")        # in the working directory, not looked for
    monkeypatch.setenv("PYTHONPATH", str(lib))
    sys.path.append(str(lib))
    before = list(sys.path)
    forget("zz_look_c")
    assert _refusal("tracker", "zz_look_c:make", "tracker.type") == (
        "tracker.type", "cannot import 'zz_look_c': no module named 'zz_look_missing_dep' (is it on sys.path / "
        "PYTHONPATH?)")
    assert sys.path == before and "zz_look_missing_dep" not in sys.modules


def test_a_package_split_between_pythonpath_and_the_working_directory_finds_its_other_part(clean, tmp_path,
                                                                                          monkeypatch, forget):
    """A namespace package with a portion on PYTHONPATH (on sys.path) and one in the working directory:
    the module's import of its sibling fails first (the package's own name), then the working
    directory is added and the namespace package sees both portions."""
    lib = tmp_path / "lib"
    (lib / "zz_look_ns").mkdir(parents=True)
    (lib / "zz_look_ns" / "laws.py").write_text("import zz_look_ns.helpers\n\ndef make():\n"
                                                 "    return zz_look_ns.helpers.X\n")
    (clean / "zz_look_ns").mkdir()
    (clean / "zz_look_ns" / "helpers.py").write_text("X = 'both parts'\n")
    monkeypatch.setenv("PYTHONPATH", str(lib))
    sys.path.append(str(lib))
    forget("zz_look_ns")
    importlib.invalidate_caches()
    assert registry.factory_for("tracker", "zz_look_ns.laws:make")() == "both parts"
    assert sys.path[-1] == str(clean)


def test_a_package_installed_after_the_first_look_up_is_seen(tmp_path, monkeypatch):
    """The entry points are cached per sys.path: a new sys.path entry (a package installed or a
    ``.pth`` added while the process runs) is read."""
    assert "zz_look_plugin" not in registry.entry_point_plugins()
    site = tmp_path / "site"
    info = site / "zz_look-1.0.dist-info"
    info.mkdir(parents=True)
    info.joinpath("METADATA").write_text("Metadata-Version: 2.1\nName: zz-look\nVersion: 1.0\n")
    info.joinpath("entry_points.txt").write_text("[formation_testbed.plugins]\nzz_look_plugin = zz_look_laws:make\n")
    monkeypatch.syspath_prepend(str(site))
    assert registry.entry_point_plugins()["zz_look_plugin"] == "zz_look_laws:make"
