"""The trust rule's parts in-process (``testbed.registry``): which directories hold the user's own code,
and whether a module name is refused before anything is imported. The CLI's side (validate, show,
run refusing ``os:system``) is tests/scenario/test_trusted_plugins.py; these are what mutation testing
judges the rule by (a subprocess cannot see a mutant)."""

import os
import sys

import pytest

from testbed import registry

ENV = registry.SCENARIO_DIRS_ENV


@pytest.fixture
def clean(monkeypatch, tmp_path):
    """No PYTHONPATH, no trusted scenario directories, the working directory an empty tmp_path."""
    monkeypatch.delenv("PYTHONPATH", raising=False)
    monkeypatch.delenv(ENV, raising=False)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    return work


def test_a_scenario_directory_is_trusted_once_by_its_absolute_path(clean, tmp_path):
    registry.trust_scenario_directory(tmp_path / "a")
    assert os.environ[ENV] == str(tmp_path / "a")
    registry.trust_scenario_directory("rel")                       # relative to the working directory
    registry.trust_scenario_directory(tmp_path / "a")              # again: kept once
    registry.trust_scenario_directory(str(clean / "rel"))          # the same, absolute: kept once
    assert os.environ[ENV].split(os.pathsep) == [str(tmp_path / "a"), str(clean / "rel")]
    registry.trust_scenario_directory(tmp_path)                    # a prefix of a known one is another one
    assert os.environ[ENV].split(os.pathsep) == [str(tmp_path / "a"), str(clean / "rel"), str(tmp_path)]


def test_trusted_directories_are_the_working_directory_the_scenarios_and_pythonpath_in_order(clean, monkeypatch,
                                                                                               tmp_path):
    assert registry.trusted_directories() == [str(clean)]
    monkeypatch.setenv(ENV, os.pathsep.join([str(tmp_path / "s1"), "", str(tmp_path / "s2")]))
    assert registry.trusted_directories() == [str(clean), str(tmp_path / "s1"), str(tmp_path / "s2")]
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(["lib", "", str(tmp_path / "s1"), str(tmp_path / "p")]))
    assert registry.trusted_directories() == [str(clean), str(tmp_path / "s1"), str(tmp_path / "s2"),
                                              str(clean / "lib"), str(tmp_path / "p")]   # '' is the working dir
    monkeypatch.setenv("PYTHONPATH", "")
    assert registry.trusted_directories() == [str(clean), str(tmp_path / "s1"), str(tmp_path / "s2")]


def _module(directory, name, text="VALUE = 1\n"):
    directory.mkdir(parents=True, exist_ok=True)
    (directory / f"{name}.py").write_text(text)


def test_the_users_module_in_the_working_directory_is_trusted_without_being_imported(clean):
    _module(clean, "zz_lab_a", "raise SystemExit('imported')\n")
    assert registry.untrusted("zz_lab_a") is None
    assert registry.untrusted("zz_lab_a.sub.deeper") is None      # a submodule of the user's package
    assert "zz_lab_a" not in sys.modules
    (clean / "zz_space").mkdir()                                   # a namespace package (no __init__.py)
    _module(clean / "zz_space", "laws")
    assert registry.untrusted("zz_space.laws") is None


def test_a_module_neither_trusted_nor_importable_is_left_to_the_import_to_report(clean):
    assert registry.untrusted("zz_nowhere_at_all") is None
    assert registry.untrusted("my-lab") is None and registry.untrusted("1lab") is None   # no module names


def test_the_standard_library_and_builtin_modules_are_refused_by_name(clean):
    for name in ("json", "os.path", "sys", "itertools", "antigravity"):
        why = registry.untrusted(name)
        top = name.split(".")[0]
        assert why is not None and why.startswith(f"module {top!r} is in the standard library"), (name, why)
    assert "antigravity" not in sys.modules


def test_a_users_module_outside_the_trusted_directories_is_refused_naming_it(clean, tmp_path, monkeypatch):
    _module(tmp_path / "elsewhere", "zz_lab_b")
    monkeypatch.syspath_prepend(str(tmp_path / "elsewhere"))       # importable, but not a trusted place
    why = registry.untrusted("zz_lab_b")
    assert why is not None and why.startswith("module 'zz_lab_b' is not in the working directory")
    monkeypatch.setenv("PYTHONPATH", str(tmp_path / "elsewhere"))  # now it is the user's
    assert registry.untrusted("zz_lab_b") is None


def test_a_module_in_a_trusted_directory_that_is_also_an_installed_root_is_refused(clean, monkeypatch):
    """The working directory holding installed code (a .venv in the checkout), the module not on
    sys.path: found in the trusted directory, refused because it is installed."""
    _module(clean, "zz_lab_c")
    monkeypatch.setattr(registry, "_installed_roots", lambda: (clean.resolve(),))
    why = registry.untrusted("zz_lab_c")
    assert why is not None and "'zz_lab_c'" in why and "installed package" in why
    monkeypatch.syspath_prepend(str(clean))                        # importable too: refused the same
    assert registry.untrusted("zz_lab_c") == why


def test_a_loaded_module_without_a_spec_is_judged_by_its_file_or_refused(clean, monkeypatch, tmp_path):
    """The import hands back what sys.modules holds, so that object is judged, not looked up again:
    the console script's ``__main__`` (``formation-testbed``: no __spec__) named by a scenario would
    run the whole CLI (``__main__:main`` with an ``argv``)."""
    monkeypatch.setitem(sys.modules, "zz_odd", object())          # no __spec__, no file
    why = registry.untrusted("zz_odd")
    assert why is not None and why.startswith("module 'zz_odd' is loaded from no file")
    made = type(sys)("zz_odd2")                                     # made in code: __spec__ None, no file
    monkeypatch.setitem(sys.modules, "zz_odd2", made)
    _module(clean, "zz_odd2")                                       # a file of that name changes nothing
    assert registry.untrusted("zz_odd2.sub") is not None
    made.__file__ = str(clean / "zz_odd2.py")                       # loaded from the user's file: theirs
    assert registry.untrusted("zz_odd2") is None
    made.__file__ = str(tmp_path / "zz_odd2.py")                    # from a file elsewhere: refused
    assert registry.untrusted("zz_odd2") is not None


def test_the_programs_main_is_the_users_only_when_it_is_their_script(clean, monkeypatch):
    main = type(sys)("__main__")
    monkeypatch.setitem(sys.modules, "__main__", main)
    assert registry.untrusted("__main__") is not None               # python -c, an interactive session
    main.__file__ = str(clean / "my_study.py")                      # python my_study.py, in the working dir
    assert registry.untrusted("__main__") is None
    venv_bin = clean / ".venv" / "bin"                              # a console script of a venv in the checkout
    monkeypatch.setattr(registry, "_installed_roots", lambda: (venv_bin.resolve(),))
    main.__file__ = str(venv_bin / "formation-testbed")
    why = registry.untrusted("__main__")
    assert why is not None and why.startswith("module '__main__' is loaded from no file")


def test_installed_roots_hold_the_scripts_directory():
    import sysconfig
    from pathlib import Path

    registry._installed_roots.cache_clear()
    assert Path(sysconfig.get_paths()["scripts"]).resolve() in registry._installed_roots()


def test_a_loaded_users_module_is_judged_by_where_it_was_loaded_from(clean, tmp_path, monkeypatch):
    _module(tmp_path / "lab", "zz_lab_d")
    monkeypatch.syspath_prepend(str(tmp_path / "lab"))
    import importlib
    module = importlib.import_module("zz_lab_d")
    try:
        assert registry.untrusted("zz_lab_d") is not None           # loaded, but from an untrusted place
        monkeypatch.chdir(tmp_path / "lab")
        assert registry.untrusted("zz_lab_d") is None
    finally:
        sys.modules.pop(module.__name__, None)


def test_a_loaded_namespace_package_is_judged_by_its_portions(clean, tmp_path, monkeypatch):
    """A namespace package (no __init__.py) has no file once imported: its __spec__'s portions say
    where it came from, so the user's own stays theirs and one from elsewhere is still refused."""
    import importlib

    (clean / "zz_space_b").mkdir()
    _module(clean / "zz_space_b", "laws")
    (tmp_path / "other" / "zz_space_c").mkdir(parents=True)
    _module(tmp_path / "other" / "zz_space_c", "laws")
    monkeypatch.syspath_prepend(str(clean))
    monkeypatch.syspath_prepend(str(tmp_path / "other"))
    try:
        for name in ("zz_space_b.laws", "zz_space_c.laws"):
            importlib.import_module(name)
        assert getattr(sys.modules["zz_space_b"], "__file__", None) is None   # loaded, and no file to judge by
        assert registry.untrusted("zz_space_b.laws") is None
        why = registry.untrusted("zz_space_c.laws")
        assert why is not None and why.startswith("module 'zz_space_c' is not in the working directory")
    finally:
        for name in ("zz_space_b", "zz_space_b.laws", "zz_space_c", "zz_space_c.laws"):
            sys.modules.pop(name, None)


def test_installed_roots_are_this_environments_and_the_base_interpreters(monkeypatch):
    """In a venv the standard library and the base interpreter's packages lie under sys.base_prefix,
    not sys.prefix: both count as installed, as do the site and user-site directories."""
    import site
    from pathlib import Path

    version = f"python{sys.version_info[0]}.{sys.version_info[1]}"
    monkeypatch.setattr(sys, "base_prefix", "/zz_base")
    monkeypatch.setattr(sys, "base_exec_prefix", "/zz_platbase")
    monkeypatch.setattr(site, "getsitepackages", lambda: ["/zz_site"])
    monkeypatch.setattr(site, "ENABLE_USER_SITE", True)
    monkeypatch.setattr(site, "getusersitepackages", lambda: "/zz_user")
    registry._installed_roots.cache_clear()
    try:
        roots = set(registry._installed_roots())
        lib = sys.platlibdir                                        # "lib", or "lib64" on some systems
        for path in (f"/zz_base/{lib}/{version}", f"/zz_platbase/{lib}/{version}", f"/zz_base/lib/{version}/site-packages",
                     f"/zz_platbase/{lib}/{version}/site-packages", "/zz_base/bin", "/zz_site", "/zz_user"):
            assert Path(path).resolve() in roots, path
        monkeypatch.setattr(site, "ENABLE_USER_SITE", False)      # user site off: not a root
        registry._installed_roots.cache_clear()
        assert Path("/zz_user").resolve() not in registry._installed_roots()
    finally:
        monkeypatch.undo()
        registry._installed_roots.cache_clear()


@pytest.mark.parametrize("error", [ImportError, ValueError])
def test_an_import_hook_that_raises_leaves_the_name_to_the_trusted_directories(clean, tmp_path, monkeypatch, error):
    """A finder on sys.meta_path that raises while looking a name up (someone's import hook) is not a
    crash of validate: the name is judged as not importable, by what the trusted directories hold."""

    class Raising:
        @staticmethod
        def find_spec(name, path=None, target=None):
            if name.startswith("zz_hooked"):
                raise error(f"hook failed for {name}")
            return None

    monkeypatch.setattr(sys, "meta_path", [Raising, *sys.meta_path])
    assert registry.untrusted("zz_hooked_a") is None               # nowhere: the import will say so
    _module(clean, "zz_hooked_b")
    assert registry.untrusted("zz_hooked_b") is None               # the user's, in the working directory
    monkeypatch.setattr(registry, "_installed_roots", lambda: (clean.resolve(),))
    why = registry.untrusted("zz_hooked_b")                         # in the working directory but installed
    assert why is not None and "'zz_hooked_b'" in why
