"""``testbed.registry``'s factory side in-process: a factory's parameters read from its signature
(``schema``), a section built by its factory (``build``) and a factory's failure as one line naming the
field (``_factory_error``), ``register``. What mutation testing judges them by (tests/test_plugins.py
runs plug-ins through the CLI and is left out of it)."""

import sys
from typing import Annotated

import numpy as np
import pytest

from testbed import registry
from testbed.registry import Context, Param
from testbed.scenario import ScenarioError


class Section:
    def __init__(self, type_name, **params):
        self.type, self.params = type_name, params


CONTEXT = Context(num_robots=2, control_dt=0.1, max_speed=0.5, max_turn_rate=1.0, robot_radius=0.15, obstacles=(),
                  rng=np.random.default_rng(0))


class Law:
    def command(self, *args):
        return None


def test_schema_reads_keyword_parameters_their_hints_defaults_and_meta():
    def factory(a: Annotated[float, Param("gain", "m", "positive")], b: int = 3, *rest,
                c: Annotated[str, "no param meta"] = "x", d="free", context=None, **more):
        return Law()

    spec = registry.schema(factory)
    assert spec.takes_context is True and list(spec.parameters) == ["a", "b", "c", "d"]    # after *rest too
    a, b, c, d = (spec.parameters[k] for k in "abcd")
    assert (a.annotation, a.meta.doc, a.meta.unit, a.meta.check) == (float, "gain", "m", "positive")
    assert a.default is registry.dataclasses.MISSING and b.default == 3 and (b.annotation, b.meta) == (int, Param())
    assert (c.annotation, c.meta) == (str, Param()) and (d.annotation, d.default) == (None, "free")
    assert registry.schema(lambda *, x: x).takes_context is False


def test_schema_of_a_class_reads_its_init_and_unreadable_hints_check_nothing():
    class Made:
        def __init__(self, gain: Annotated[float, Param("k")] = 1.0):
            self.gain = gain

    spec = registry.schema(Made)
    assert spec.parameters["gain"].annotation is float and spec.parameters["gain"].meta.doc == "k"

    def unresolved(gain: "NoSuchType" = 1.0, n: int = 2):  # noqa: F821
        return Law()

    spec = registry.schema(unresolved)
    assert spec.parameters["gain"].annotation is None and spec.parameters["n"].annotation is int
    assert spec.takes_context is False
    for no_signature in (max, dict):                               # no signature to read: nothing checked
        assert registry.schema(no_signature) == registry.Schema({}, False)
        assert registry.schema(no_signature).takes_context is False


def test_build_calls_the_factory_with_the_sections_parameters_and_the_context(monkeypatch):
    seen = {}

    def factory(*, gain: float = 1.0, context):
        seen.update(gain=gain, context=context)
        return Law()

    monkeypatch.setitem(registry._registered["tracker"], "zz_law", factory)
    assert isinstance(registry.build("tracker", Section("zz_law", gain=2.5), CONTEXT), Law)
    assert seen == {"gain": 2.5, "context": CONTEXT}


def test_a_factory_that_fails_is_one_line_naming_the_field_it_names(monkeypatch):
    def refusing(*, gain: float = 1.0, gain_max: float = 2.0):
        if gain > gain_max:
            raise ValueError("gain_max: must be at least gain")
        if gain < 0:
            raise ValueError("gain must be ≥ 0,\n  got a negative one")
        if gain == 0:
            raise RuntimeError("zero")
        if gain == 0.5:
            raise KeyError()
        return Law()

    monkeypatch.setitem(registry._registered["coordinator"], "zz_refusing", refusing)
    monkeypatch.setattr(registry, "REQUIRED_METHODS", {**registry.REQUIRED_METHODS, "coordinator": ("command",)})
    cases = [({"gain": 3.0}, "coordinator.gain_max", "must be at least gain"),
             ({"gain": -1.0}, "coordinator.gain", "must be ≥ 0, got a negative one"),
             ({"gain": 0.0}, "coordinator", "zz_refusing: RuntimeError: zero"),
             ({"gain": 0.5}, "coordinator", "zz_refusing: KeyError: KeyError")]
    for params, field, message in cases:
        with pytest.raises(ScenarioError) as refused:
            registry.build("coordinator", Section("zz_refusing", **params), CONTEXT)
        assert (refused.value.field_path, refused.value.message) == (field, message)
    with pytest.raises(ScenarioError) as unknown:                 # an unknown parameter: the factory's TypeError
        registry.build("coordinator", Section("zz_refusing", gian=1.0), CONTEXT)
    assert unknown.value.field_path == "coordinator" and unknown.value.message.startswith("zz_refusing: ")


def test_what_a_factory_makes_must_have_what_the_loop_calls(monkeypatch):
    monkeypatch.setitem(registry._registered["tracker"], "zz_bare", lambda: object())
    monkeypatch.setitem(registry._registered["tracker"], "zz_none", lambda: None)
    monkeypatch.setitem(registry._registered["safety"], "zz_none", lambda: None)
    with pytest.raises(ScenarioError) as bare:
        registry.build("tracker", Section("zz_bare"), CONTEXT)
    assert (bare.value.field_path, bare.value.message) == (
        "tracker.type", "'zz_bare' made a object, which has no command(): see controllers.protocols")
    with pytest.raises(ScenarioError) as none:
        registry.build("tracker", Section("zz_none"), CONTEXT)
    assert (none.value.field_path, none.value.message) == ("tracker.type", "'zz_none' returned None")
    assert registry.build("safety", Section("zz_none"), CONTEXT) is None       # no filter


def test_register_adds_a_named_factory_of_a_known_kind(monkeypatch):
    monkeypatch.setitem(registry._registered, "tracker", dict(registry._registered["tracker"]))

    def law():
        return Law()

    assert registry.register("tracker", "zz_registered")(law) is law
    assert registry.factory_for("tracker", "zz_registered") is law and "zz_registered" in registry.builtin_names("tracker")
    with pytest.raises(ValueError):
        registry.register("trackers", "x")


def test_schema_reads_past_context_and_resolves_a_classs_string_hints():
    def context_first(*, context, gain: float = 1.0):
        return Law()

    spec = registry.schema(context_first)
    assert spec.takes_context is True and list(spec.parameters) == ["gain"]

    class Stringy:
        def __init__(self, gain: "float" = 1.0):
            self.gain = gain

    assert registry.schema(Stringy).parameters["gain"].annotation is float


def test_a_value_error_not_naming_a_parameter_is_the_sections_without_its_type(monkeypatch):
    def refusing(*, gain: float = 1.0):
        raise ValueError("out of range")

    monkeypatch.setitem(registry._registered["tracker"], "zz_range", refusing)
    with pytest.raises(ScenarioError) as refused:
        registry.build("tracker", Section("zz_range"), CONTEXT)
    assert (refused.value.field_path, refused.value.message) == ("tracker", "zz_range: out of range")
    with pytest.raises(ValueError, match="trackers"):
        registry.register("trackers", "x")


def test_importing_a_factory_names_what_is_missing_or_what_raised(tmp_path, monkeypatch):
    monkeypatch.delenv("PYTHONPATH", raising=False)
    monkeypatch.delenv(registry.SCENARIO_DIRS_ENV, raising=False)
    # the import puts the working directory on sys.path: undone after the test, or a later run in
    # the same process (mutmut's clean run after its stats run) finds this run's zz_raises.py in a
    # directory no longer trusted, and the trust rule rightly refuses it
    monkeypatch.setattr(sys, "path", list(sys.path))
    monkeypatch.chdir(tmp_path)
    (tmp_path / "zz_raises.py").write_text("raise RuntimeError('boom')\n")
    (tmp_path / "zz_nested.py").write_text("class Holder:\n    @staticmethod\n    def make():\n        return 1\n")
    cases = [("zz_absent.laws:make", "cannot import 'zz_absent.laws': no module named 'zz_absent'"),
             ("zz_raises:make", "importing 'zz_raises' raised RuntimeError: boom"),
             ("zz_nested:Holder.absent", "module 'zz_nested' has no attribute 'Holder.absent'")]
    for target, message in cases:
        with pytest.raises(ScenarioError) as refused:
            registry.factory_for("tracker", target, "tracker.type")
        assert refused.value.field_path == "tracker.type" and refused.value.message.startswith(message), \
            refused.value.message
    assert registry.factory_for("tracker", "zz_nested:Holder.make")() == 1
    for name in ("zz_raises", "zz_nested"):
        sys.modules.pop(name, None)
