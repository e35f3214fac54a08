"""A scenario file is safe to open (issue 23, item 1): its ``type:`` names only code the user chose
to trust — a plug-in an installed package registered (entry points ``formation_testbed.plugins``)
or a module of their own (the working directory, the scenario file's directory, PYTHONPATH).
Anything else is refused before it is imported, one line naming the field, exit 2."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml

from testbed import registry
from testbed.scenario import ScenarioError

CHECKOUT = Path(__file__).parents[2]

TRACKER_MODULE = '''
from testbed.factories import paper_tracker


def make_tracker(*, context):
    return paper_tracker(context=context)


def unregistered(*, context):
    return paper_tracker(context=context)
'''


def _cli(*args, cwd, env=None):
    return subprocess.run([sys.executable, "-m", "testbed", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=120)


def _env(**changes):
    """The environment without the user's PYTHONPATH, the checkout importable (as an install is)."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "FORMATION_TESTBED_SCENARIO_DIRS")}
    env.update(changes)
    return env


@pytest.mark.slow
@pytest.mark.parametrize("section", [
    {"tracker": {"type": "os:system", "command": "touch marker"}},
    {"coordinator": {"type": "shutil:rmtree", "path": "victim"}},
    {"tracker": {"type": "subprocess:getoutput", "cmd": "touch marker"}},
])
def test_a_standard_library_callable_is_refused_by_validate_show_and_run_and_never_called(tmp_path, section):
    (tmp_path / "victim").mkdir()
    (tmp_path / "victim" / "keep").write_text("data")
    kind = next(iter(section))
    path = tmp_path / "shared.yaml"
    path.write_text(yaml.safe_dump({"name": "shared", "backend": "kinematic", "duration": 1.0, **section}))
    for command in (["validate", path], ["show", path], ["run", path, "--no-video", "--out", tmp_path / "out"]):
        proc = _cli(*command, cwd=tmp_path)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2, proc.stderr
        assert len(lines) == 1 and lines[0].startswith(f"error: {path}: {kind}.type: "), proc.stderr
        assert "refused" in lines[0] and "standard library" in lines[0]
    assert not (tmp_path / "marker").exists()
    assert (tmp_path / "victim" / "keep").read_text() == "data"
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
@pytest.mark.parametrize("where", ["elsewhere", "beside the venv"])
def test_the_console_scripts_main_is_refused_by_validate_show_and_run(tmp_path, where):
    """``formation-testbed`` runs as ``__main__`` with no __spec__: named by a scenario
    (``__main__:main`` with an ``argv``) it would run any command the file chose, under plain
    ``validate``. Refused like any module that is not the user's, also with the working directory
    holding the venv (its scripts directory is an installed root)."""
    script = Path(sys.executable).parent / "formation-testbed"
    assert script.exists(), f"the console script is installed beside {sys.executable}"
    cwd = tmp_path if where == "elsewhere" else Path(sys.executable).resolve().parents[2]
    path = tmp_path / "shared.yaml"
    argv = ["run", "carry_triangle", "--backend", "kinematic", "--no-video", "--quiet", "--set", "duration=0.1",
            "--out", str(tmp_path / "pwned")]
    path.write_text(yaml.safe_dump({"name": "shared", "backend": "kinematic", "duration": 1.0,
                                    "tracker": {"type": "__main__:main", "argv": argv}}))
    for command in (["validate", path], ["show", path], ["run", path, "--no-video", "--out", tmp_path / "out"]):
        proc = subprocess.run([str(script), *map(str, command)], capture_output=True, text=True, cwd=cwd,
                              env=_env(), timeout=120)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2, proc.stderr
        assert len(lines) == 1 and lines[0].startswith(f"error: {path}: tracker.type: "), proc.stderr
        assert "refused" in lines[0] and "'__main__'" in lines[0], lines[0]
    assert not (tmp_path / "pwned").exists() and not (tmp_path / "out").exists()


def test_refused_modules_are_not_imported():
    """Importing is running: ``this`` prints, ``antigravity`` opens a browser."""
    code = textwrap.dedent("""
        import sys
        from testbed import registry
        from testbed.scenario import ScenarioError
        for name in ("this", "antigravity", "subprocess", "http.server", "xml.etree.ElementTree"):
            try:
                registry.factory_for("tracker", name + ":main")
            except ScenarioError as exc:
                assert exc.field_path == "tracker.type" and "refused" in exc.message, exc
            else:
                raise AssertionError(name)
        print(sorted({"this", "antigravity", "webbrowser", "http.server", "xml.etree"} & set(sys.modules)))
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=CHECKOUT, timeout=60,
                          env=_env())
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"          # and not the Zen of Python


def test_an_installed_package_that_did_not_register_is_refused_even_from_inside_the_working_directory(monkeypatch):
    """A ``.venv`` inside the checkout puts site-packages under the working directory: being there
    does not make an installed package the user's own code."""
    site_packages = Path(yaml.__file__).resolve().parents[1]
    monkeypatch.chdir(site_packages)
    monkeypatch.setenv("PYTHONPATH", str(site_packages))
    with pytest.raises(ScenarioError) as info:
        registry.factory_for("coordinator", "yaml:dump", "coordinator.type")
    assert info.value.field_path == "coordinator.type" and "installed package" in info.value.message


@pytest.mark.slow
def test_a_module_next_to_the_scenario_file_runs_from_any_working_directory(tmp_path):
    lab = tmp_path / "study"
    (lab / "next_lab").mkdir(parents=True)
    (lab / "next_lab" / "__init__.py").write_text("")
    (lab / "next_lab" / "laws.py").write_text(TRACKER_MODULE)
    (lab / "s.yaml").write_text(yaml.safe_dump({"name": "s", "backend": "kinematic", "duration": 1.0,
                                                "tracker": {"type": "next_lab.laws:make_tracker"}}))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    proc = _cli("validate", lab / "s.yaml", cwd=elsewhere, env=_env())
    assert proc.returncode == 0, proc.stderr
    proc = _cli("run", lab / "s.yaml", "--no-video", "--quiet", "--out", elsewhere / "out", cwd=elsewhere, env=_env())
    assert proc.returncode == 0, proc.stderr
    assert yaml.safe_load((elsewhere / "out" / "scenario.yaml").read_text())["tracker"]["type"] == \
        "next_lab.laws:make_tracker"


def test_a_plugin_registered_by_an_installed_package_is_named_by_its_entry_point_and_nothing_else_there(
        tmp_path, monkeypatch):
    installed = tmp_path / "site"
    (installed / "fake_lab-1.0.dist-info").mkdir(parents=True)
    (installed / "fake_lab-1.0.dist-info" / "METADATA").write_text("Metadata-Version: 2.1\nName: fake-lab\n"
                                                                   "Version: 1.0\n")
    (installed / "fake_lab-1.0.dist-info" / "entry_points.txt").write_text(
        "[formation_testbed.plugins]\nfake_pursuit = fake_lab_laws:make_tracker\n")
    (installed / "fake_lab_laws.py").write_text(TRACKER_MODULE)
    (installed / "fake_lab_other.py").write_text(TRACKER_MODULE)
    monkeypatch.syspath_prepend(str(installed))          # importable, as an installed package is
    monkeypatch.delenv("PYTHONPATH", raising=False)
    monkeypatch.delenv("FORMATION_TESTBED_SCENARIO_DIRS", raising=False)
    (tmp_path / "work").mkdir()
    monkeypatch.chdir(tmp_path / "work")
    with pytest.raises(ScenarioError) as info:   # in the same place, but not registered
        registry.factory_for("tracker", "fake_lab_other:make_tracker")
    assert "refused" in info.value.message and "fake_lab_other" not in sys.modules
    assert registry.factory_for("tracker", "fake_pursuit").__module__ == "fake_lab_laws"
    assert registry.factory_for("tracker", "fake_lab_laws:make_tracker").__module__ == "fake_lab_laws"
    with pytest.raises(ScenarioError):           # the entry point names one factory, not its module
        registry.factory_for("tracker", "fake_lab_laws:unregistered")


def test_a_type_given_on_the_command_line_goes_through_the_same_rule(tmp_path):
    proc = _cli("show", "carry_triangle", "--set", "tracker.type=os:system", cwd=tmp_path, env=_env())
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert "tracker.type" in lines[0] and "refused" in lines[0] and "standard library" in lines[0]
