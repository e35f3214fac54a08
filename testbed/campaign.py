"""Campaigns: a scenario over N seeded draws of a fault set → success rate, with what broke.

Trial s (s = 0 … N−1) runs the scenario with seed s and the fault set drawn from its own
Generator ``default_rng([DRAW_SEED, s])`` (so trial s is the same trial in every campaign,
whatever N). A trial *succeeds* when the run completed, the payload was not dropped and it
ended in its goal region (no payload: completed). Reported:

* success rate k / N with its 95 % Wilson score interval (Wilson 1927: good at rates near 1
  and small N, where the normal approximation gives intervals past 100 %);
* time to goal (mean and max over the successes), payload error at the end (mean, max);
* for each failed trial what broke it: the trial is run again with each of its faults left
  out in turn, and the faults whose removal makes it succeed are named; a failure no single
  removal cures is run once more with all of them left out: "combined" if that succeeds,
  "not the faults: ..." if it fails too (a duration too short, a scenario that fails without
  faults). Only failures are rerun, so this costs little when the scheme is robust.

A sweep (``--sweep communication.delay=0,0.05,0.1``, or a fault set's parameter,
``--sweep fault_set.push.force=0,10,20``) repeats the campaign per value and plots the success
rate against it with the Wilson intervals (a push-force sweep marks the carried plate's friction
limit μ m g). Trials run on the sweep's pools (``testbed.sweep.pools``: spawned local workers,
or Ray).

Fault sets (``testbed.realism.fault_sets``): ``standard``, ``none``, or a YAML file with ranges
to draw from; ``--set fault_set.TYPE.FIELD=VALUE`` changes one. The standard set: Gaussian
sensing noise (5 mm, 0.01 rad), wheel noise on every robot (std 5 %, bias drawn in ±2 %), one
stall of a random robot for 2–5 s, one 10 N × 0.5 s push across the path (on the payload, else
on a robot; below the shipped plate's friction limit on the decks, μ m g = 15.7 N), all
starting at random times in [3, 20] s, 50 ms link delay and 5 % Bernoulli loss.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import sys
import time
import typing
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from testbed.realism.fault_sets import NAMED, PREFIX, SECTIONS, STANDARD, draw, load_fault_set, with_parameters
from testbed.scenario import Scenario, ScenarioError, load_scenario

DRAW_SEED = 13_2026
Z_95 = 1.959963984540054


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (successes out of n), as (low, high)."""
    if n <= 0:
        return 0.0, 1.0
    p = successes / n
    denominator = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z / denominator * math.sqrt(p * (1.0 - p) / n + z * z / (4 * n * n))
    # the interval holds p; in floating point centre + half can land a bit below 1 at k = n (and
    # a plot's error bar p − low, high − p must not go negative)
    return max(0.0, min(p, centre - half)), min(1.0, max(p, centre + half))


def standard_faults(scenario: Scenario, rng: np.random.Generator) -> dict:
    """One draw of the standard fault set as scenario overrides (see the module docstring)."""
    return draw(STANDARD, scenario, rng)


def task_path(scenario: Scenario):
    """p0(s) of the scenario (a planned path as its own seed plans it: ``testbed.build.prepare``)."""
    from testbed.build import build_path, prepare

    return prepare(scenario).path if scenario.path.type == "planned" else build_path(scenario)


def robot_fails(scenario: Scenario, rng: np.random.Generator) -> dict:
    """One robot, drawn, fails for good (``fail``) at a time drawn uniformly in the middle third
    of the leader's nominal traverse T = L / c0 (L the path's length, c0 the coordinator's leader
    speed): [T/3, 2T/3] s. Timed, not triggered by the leader's progress, so that every controller
    meets the same failure at the same time in trial s."""
    c0 = scenario.coordinator.get("c0")
    if not c0:
        raise ScenarioError("coordinator.c0", f"robot_fails times the failure by the leader's speed c0; coordinator "
                            f"type {scenario.coordinator.type!r} has none")
    traverse_s = task_path(scenario).length / c0
    robot = int(rng.integers(scenario.robots.count))
    return {"faults": [{"type": "fail", "robot": robot, "at": float(rng.uniform(traverse_s / 3, 2 * traverse_s / 3))}]}


# name → draw(scenario, rng) -> overrides. The sets named in ``testbed.realism.fault_sets.NAMED``
# are drawn from their specs (and take fault_set.TYPE.FIELD parameters); a plain function added
# here is a set without parameters
FAULT_SETS = {"standard": standard_faults, "none": lambda scenario, rng: {}, "robot_fails": robot_fails}


def resolve_fault_set(fault_set: str, parameters: dict | None = None):
    """``--faults`` (a name, or a YAML file of a fault set) and its ``fault_set.*`` parameters →
    draw(scenario, rng)."""
    spec = fault_set_spec(fault_set, parameters)
    return FAULT_SETS[fault_set] if spec is None else lambda scenario, rng: draw(spec, scenario, rng)


def fault_set_spec(fault_set: str, parameters: dict | None = None) -> dict | None:
    """The set's spec (``testbed.realism.fault_sets``) with its parameters applied, every key
    checked to name a field (``check_fault_set_fields``); None for a plain function of
    ``FAULT_SETS``, which takes no parameters. Errors name the set (its name or file)."""
    parameters = parameters or {}
    if fault_set in FAULT_SETS and fault_set not in NAMED:   # a plain function
        if not parameters:
            return None
        raise ScenarioError(next(iter(parameters)), f"the fault set {fault_set!r} takes no parameters", fault_set)
    if fault_set in NAMED:
        spec = NAMED[fault_set]
    elif fault_set.endswith((".yaml", ".yml")) or Path(fault_set).is_file():
        spec = load_fault_set(fault_set)
    else:
        raise ScenarioError("--faults", f"unknown fault set {fault_set!r}; known: {', '.join(FAULT_SETS)}, "
                            "or a YAML file of one")
    try:
        check_fault_set_fields(spec, parameters)
        return with_parameters(spec, parameters) if parameters else spec
    except ScenarioError as exc:
        raise exc.with_source(fault_set) from None


# a fault set's entry may give a push its direction (across, along, [x, y, z]): the set's own key,
# turned into the scenario's force when drawn
SET_ONLY_KEYS = ("direction",)


def set_fields(head: str) -> list[str]:
    """The keys a fault set may give under ``head``: an entry's (``faults``: the scenario's Fault
    fields and the set's own), or a section's (``sensing``, ``communication``: its fields)."""
    hints = typing.get_type_hints(Scenario)
    if head == "faults":
        fault = typing.get_args(hints["faults"])[0]   # tuple[Fault, ...]
        return [f.name for f in dataclasses.fields(fault)] + list(SET_ONLY_KEYS)
    return [f.name for f in dataclasses.fields(hints[head])]


def check_fault_set_fields(spec: dict, parameters: dict) -> None:
    """Every key of the set and of its ``fault_set.HEAD.FIELD`` parameters names a field, else
    refused naming it (a misspelt key would be dropped by a backend that skips the entry, or
    refused only once a trial is drawn): an entry's type and keys, a section's keys."""
    from testbed.scenario import FAULT_TYPES
    from testbed.scenario.fields import _unknown

    entry_keys = set_fields("faults")
    for k, entry in enumerate(spec.get("faults", [])):
        if entry["type"] not in FAULT_TYPES:
            hint = difflib.get_close_matches(str(entry["type"]), FAULT_TYPES, n=1)
            raise ScenarioError(f"faults.{k}.type", f"must be one of {' | '.join(FAULT_TYPES)}, got {entry['type']!r}"
                                + (f" (did you mean {hint[0]!r}?)" if hint else ""))
        for key in entry:
            if key not in entry_keys:
                raise ScenarioError(f"faults.{k}.{key}", _unknown(key, entry_keys))
    for section in SECTIONS:
        known = set_fields(section)
        for key in spec.get(section, {}):
            if key not in known:
                raise ScenarioError(f"{section}.{key}", _unknown(key, known))
    for key in parameters:
        parts = key[len(PREFIX):].split(".") if key.startswith(PREFIX) else []
        if len(parts) == 2:   # other shapes are refused by with_parameters, saying which it expects
            known = set_fields(parts[0] if parts[0] in SECTIONS else "faults")
            if parts[1] not in known:
                raise ScenarioError(key, _unknown(parts[1], known))


@dataclass
class Trial:
    seed: int
    overrides: dict
    scenario: Scenario
    metrics: dict | None = None
    error: str | None = None
    broken_by: list[str] = field(default_factory=list)

    @property
    def success(self) -> bool:
        return self.metrics is not None and trial_success(self.metrics)


def trial_success(metrics: dict) -> bool:
    """Completed, not dropped, payload (if any) in its goal region."""
    if "success" in metrics and metrics["success"] is not None:
        return bool(metrics["success"])
    payload = metrics.get("payload") or {}
    if not metrics.get("completed"):
        return False
    if payload.get("mode", "none") == "none" or payload.get("final_position_error") is None:
        return True   # no payload, or none simulated (the kinematic backends)
    return not payload.get("dropped") and bool(payload.get("in_goal"))


def plan_trials(scenario: Scenario, draws: int, fault_set: str, extra: dict, *, source: str | None = None) -> list[Trial]:
    """The N trials, each one's scenario built and checked; ``extra`` keys ``fault_set.*`` change
    the fault set, the others the scenario. A trial whose draw makes its scenario invalid (a
    fault drawn past the run's end, a robot index the scenario has not) is refused naming the
    set's own field and the trial (``source``: how errors name the scenario, default its name)."""
    parameters = {k: v for k, v in extra.items() if k.startswith(PREFIX)}
    extra = {k: v for k, v in extra.items() if not k.startswith(PREFIX)}
    spec = fault_set_spec(fault_set, parameters)
    faults_of = FAULT_SETS[fault_set] if spec is None else lambda scenario, rng: draw(spec, scenario, rng)
    base = scenario.to_dict()
    trials = []
    for s in range(draws):
        try:
            overrides = {**faults_of(scenario, np.random.default_rng([DRAW_SEED, s])), **extra}
            trials.append(Trial(s, overrides, _with(base, overrides, seed=s)))
        except ScenarioError as exc:
            raise _trial_error(exc, s, scenario, fault_set, spec, {**parameters, **extra}, source) from None
    return trials


def _trial_error(exc: ScenarioError, seed: int, scenario: Scenario, fault_set: str, spec: dict | None,
                 given: dict, source: str | None) -> ScenarioError:
    """A trial's refusal in the user's terms: a drawn fault's field as the set's entry (its index
    in the set, not in the trial's list of faults; a ``fault_set.TYPE.FIELD`` parameter as given),
    a drawn section's field as the set's, named by the set and the trial; anything else, and what
    the campaign's own overrides (``given``, with the set's parameters) replaced, by the scenario."""
    head, _, rest = exc.field_path.partition(".")
    where, label = exc.field_path, source or scenario.name
    if head == "faults" and (spec is None or "faults" in spec) and "faults" not in given:   # drawn by the set
        label = fault_set
        index, _, field_ = rest.partition(".")
        j = _entry_of(spec, scenario, int(index)) if spec is not None and index.isdigit() else None
        if j is not None:
            kind = spec["faults"][j]["type"]
            where = f"faults.{j}.{field_}" if field_ else f"faults.{j}"
            if f"{PREFIX}{kind}.{field_}" in given:
                where = f"{PREFIX}{kind}.{field_}"
    elif head in SECTIONS and spec is not None and rest in spec.get(head, {}) and exc.field_path not in given:
        label = fault_set
        if f"{PREFIX}{exc.field_path}" in given:
            where = f"{PREFIX}{exc.field_path}"
    if label == fault_set:   # drawn: this trial's draw, not every trial's
        return ScenarioError(where, f"{exc.message} (trial {seed} of {scenario.name}{_extra(given)})", label)
    return ScenarioError(where, exc.message, exc.source or label)


def _entry_of(spec: dict, scenario: Scenario, k: int) -> int | None:
    """Which entry of the set drew fault k of a trial (an entry draws one fault per robot it
    names, none on a backend it does not apply to)."""
    end = 0
    for j, entry in enumerate(spec["faults"]):
        end += len(draw({"faults": [entry]}, scenario, np.random.default_rng(0))["faults"])
        if k < end:
            return j
    return None


def _with(base: dict, overrides: dict, **changes) -> Scenario:
    from testbed.scenario import scenario_from_dict

    return scenario_from_dict(base, overrides={**overrides, "recorder.video": False}, **changes)


def _execute_all(tasks: list[Scenario], *, workers: int, ray, done=None) -> list[dict]:
    """Run the scenarios on a pool; replies in order ({status, metrics, error}); ``done(i, reply)``
    is called as each one finishes (progress, partial results)."""
    from testbed.sweep.pools import POLL_S, LocalPool, RayPool, execute

    done = done or (lambda i, reply: None)
    if not tasks:
        return []
    if workers <= 1 and not ray:
        replies = []
        for i, s in enumerate(tasks):
            replies.append(execute({"scenario": s, "plots": False}))
            done(i, replies[-1])
        return replies
    pool = RayPool(workers, None if ray is True else str(ray)) if ray else LocalPool(min(workers, len(tasks)))
    replies: list[dict | None] = [None] * len(tasks)
    queue = list(range(len(tasks)))
    try:
        while queue or pool.busy:
            while queue and pool.busy < pool.capacity:
                i = queue.pop(0)
                pool.submit(i, {"scenario": tasks[i], "plots": False})
            for i, reply in pool.wait(POLL_S):
                replies[i] = reply
                done(i, reply)
        pool.close()
        pool = None
    finally:
        if pool is not None:
            pool.close(abandon=True)
    return replies


def run_campaign(scenario: Scenario, *, draws: int, fault_set: str = "standard", extra: dict | None = None,
                 workers: int = 1, ray=None, blame: int = 10, progress=None, trials: list[Trial] | None = None) -> dict:
    """N trials of ``scenario`` under the fault set; returns the summary (see ``summarize``).

    blame: how many failed trials (the first ones) to rerun with each fault left out; the other
    failures name their *suspect*, the last fault to start before the run ended.
    progress: a stream for one line per finished trial (None: quiet).
    trials: the trials as ``plan_trials`` planned them already (the command checks every one before
    it writes anything); None: planned here.
    """
    started = time.monotonic()
    if trials is None:
        trials = plan_trials(scenario, draws, fault_set, dict(extra or {}))

    def note(i, reply):
        if progress is not None:
            t = trials[i]
            t.metrics = reply.get("metrics")
            print(f"{scenario.name}{_extra(extra or {})}: trial {t.seed} {'ok' if t.success else 'FAILED'}"
                  f" ({_why(t) if not t.success else 'success'})", file=progress, flush=True)

    for trial, reply in zip(trials, _execute_all([t.scenario for t in trials], workers=workers, ray=ray, done=note)):
        trial.metrics, trial.error = reply.get("metrics"), reply.get("error")
    failed = [t for t in trials if not t.success]
    if blame:
        _blame(failed[:blame], workers=workers, ray=ray)
    for trial in failed[blame:]:
        trial.broken_by = [f"suspect: {_suspect(trial)}"]
    return summarize(scenario, trials, fault_set, extra or {}, time.monotonic() - started)


def _suspect(trial: Trial) -> str:
    """The timed fault that started last before the run ended (a guess, not an ablation)."""
    from testbed.realism.faults import fault_label
    from testbed.scenario import Fault

    end = trial.metrics["sim_time"] if trial.metrics else float("inf")
    timed = [f for f in trial.overrides.get("faults", []) if "at" in f and f["at"] <= end]
    if not timed:
        return "none timed"
    last = max(timed, key=lambda f: f["at"])
    return fault_label(Fault(**last)) + f" at {last['at']:.1f} s"


def _fault_parts(overrides: dict) -> list[tuple[str, dict]]:
    """The trial's faults as named, separately removable parts."""
    from testbed.realism.faults import fault_label
    from testbed.scenario import Fault

    parts = []
    faults = overrides.get("faults", [])
    for k, f in enumerate(faults):
        rest = [g for j, g in enumerate(faults) if j != k]
        parts.append((fault_label(Fault(**f)), {"faults": rest}))
    if overrides.get("sensing.position_noise") or overrides.get("sensing.heading_noise"):
        parts.append(("sensing noise", {"sensing.position_noise": 0.0, "sensing.heading_noise": 0.0}))
    if overrides.get("communication.delay"):
        parts.append(("link delay", {"communication.delay": 0.0}))
    if overrides.get("communication.loss"):
        parts.append(("link loss", {"communication.loss": 0.0}))
    return parts


def _blame(failed: list[Trial], *, workers: int, ray) -> None:
    jobs = []
    for trial in failed:
        base = trial.scenario.to_dict()
        for label, removal in _fault_parts(trial.overrides):
            jobs.append((trial, label, _with(base, {**trial.overrides, **removal})))   # base holds the trial's seed
    replies = _execute_all([j[2] for j in jobs], workers=workers, ray=ray)
    for (trial, label, _), reply in zip(jobs, replies):
        if reply.get("metrics") is not None and trial_success(reply["metrics"]):
            trial.broken_by.append(label)
    # no single removal cures it: run it once with every fault left out, to tell faults acting
    # together from a trial that fails without any (a duration too short, a scenario that fails)
    uncured = [t for t in failed if not t.broken_by]
    replies = _execute_all([_with(t.scenario.to_dict(), {**t.overrides, **_without_faults(t.overrides)})
                            for t in uncured], workers=workers, ray=ray)
    for trial, reply in zip(uncured, replies):
        cured = reply.get("metrics") is not None and trial_success(reply["metrics"])
        trial.broken_by = ["combined"] if cured else [NOT_THE_FAULTS]


NOT_THE_FAULTS = "not the faults: fails with all of them left out"


def _without_faults(overrides: dict) -> dict:
    """Every part ``_fault_parts`` names, left out at once."""
    removal = {}
    for _, part in _fault_parts(overrides):
        removal.update(part)
    if "faults" in overrides:
        removal["faults"] = []
    return removal


def _why(trial: Trial) -> str:
    if trial.metrics is None:
        return f"error: {trial.error}"
    m = trial.metrics
    payload = m.get("payload") or {}
    if payload.get("dropped"):
        return "payload dropped"
    if not m.get("completed"):
        return f"not completed ({m.get('end_reason')}, leader at {m.get('leader_progress', 0):.0%})"
    return f"payload {payload['final_position_error']:.3f} m from goal"


def summarize(scenario: Scenario, trials: list[Trial], fault_set: str, extra: dict, elapsed_s: float) -> dict:
    n = len(trials)
    ok = [t for t in trials if t.success]
    low, high = wilson_interval(len(ok), n)
    times = [t.metrics["sim_time"] for t in ok]
    errors = [t.metrics["payload"]["final_position_error"] for t in trials
              if t.metrics is not None and (t.metrics.get("payload") or {}).get("final_position_error") is not None]
    return {
        "scenario": scenario.name, "backend": scenario.backend, "fault_set": fault_set, "extra": extra,
        "draws": n, "successes": len(ok), "success_rate": len(ok) / n if n else None,
        "wilson_95": [low, high],
        "time_to_goal_mean": float(np.mean(times)) if times else None,
        "time_to_goal_max": float(np.max(times)) if times else None,
        "payload_error_mean": float(np.mean(errors)) if errors else None,
        "payload_error_max": float(np.max(errors)) if errors else None,
        "failures": [{"seed": t.seed, "why": _why(t), "broken_by": t.broken_by} for t in trials if not t.success],
        "elapsed_s": elapsed_s,
        "trials": [{"seed": t.seed, "success": t.success, "overrides": t.overrides,
                    "end_reason": None if t.metrics is None else t.metrics["end_reason"],
                    "sim_time": None if t.metrics is None else t.metrics["sim_time"],
                    "payload_error": None if t.metrics is None else (t.metrics.get("payload") or {}).get("final_position_error"),
                    "estimation_error_mean": None if t.metrics is None else t.metrics.get("estimation_error_mean"),
                    "error": t.error} for t in trials],
    }


def table(summary: dict) -> str:
    """The campaign's results as a Markdown table plus its failures."""
    s = summary
    low, high = s["wilson_95"]
    fmt = lambda v, unit="": "n/a" if v is None else f"{v:.2f}{unit}"
    lines = [
        "| scenario | fault set | draws | success | 95 % Wilson | time to goal mean / max | payload error mean / max |",
        "|---|---|---|---|---|---|---|",
        f"| {s['scenario']} | {s['fault_set']}{_extra(s['extra'])} | {s['draws']} | {s['successes']}/{s['draws']} "
        f"({100 * s['success_rate']:.0f} %) | {100 * low:.1f}–{100 * high:.1f} % | "
        f"{fmt(s['time_to_goal_mean'], ' s')} / {fmt(s['time_to_goal_max'], ' s')} | "
        f"{fmt(s['payload_error_mean'], ' m')} / {fmt(s['payload_error_max'], ' m')} |",
    ]
    if s["failures"]:
        lines += ["", "| failed seed | what happened | broken by |", "|---|---|---|"]
        lines += [f"| {f['seed']} | {f['why']} | {', '.join(f['broken_by'])} |" for f in s["failures"]]
    return "\n".join(lines)


def summary_table(summaries: list[dict]) -> str:
    """Every campaign of the command (each scenario, each swept value) in one Markdown table: what
    ``campaign`` prints at its end."""
    fmt = lambda v, unit="": "n/a" if v is None else f"{v:.2f}{unit}"
    lines = ["| scenario | fault set | draws | success | 95 % Wilson | time to goal mean / max | "
             "payload error mean / max | failures |", "|---|---|---|---|---|---|---|---|"]
    for s in summaries:
        low, high = s["wilson_95"]
        lines.append(f"| {s['scenario']} | {s['fault_set']}{_extra(s['extra'])} | {s['draws']} | "
                     f"{s['successes']}/{s['draws']} ({100 * s['success_rate']:.0f} %) | {100 * low:.1f}–{100 * high:.1f} % | "
                     f"{fmt(s['time_to_goal_mean'], ' s')} / {fmt(s['time_to_goal_max'], ' s')} | "
                     f"{fmt(s['payload_error_mean'], ' m')} / {fmt(s['payload_error_max'], ' m')} | "
                     f"{len(s['failures'])} |")
    return "\n".join(lines)


def _extra(extra: dict) -> str:
    return "" if not extra else " + " + ", ".join(f"{k}={v}" for k, v in extra.items())


GRAVITY = 9.81


def friction_limit_n(scenario: Scenario) -> float | None:
    """μ m g (N): the largest horizontal force friction holds a carried plate against on the decks."""
    return scenario.payload.friction * scenario.payload.mass * GRAVITY if scenario.payload.mode == "carry" else None


def plot_sweep(summaries: list[dict], key: str, path: Path, marks: dict | None = None) -> Path:
    """Success rate (with the 95 % Wilson interval) against the swept value, one line per scenario;
    ``marks``: {label: x} drawn as vertical lines (e.g. the plate's friction limit)."""
    fig = sweep_figure(summaries, key, marks)
    fig.savefig(path, dpi=120)
    return path


def sweep_figure(summaries: list[dict], key: str, marks: dict | None = None):
    """The figure ``plot_sweep`` writes: the 95 % line in the legend, the swept field's unit on x."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    for name in dict.fromkeys(s["scenario"] for s in summaries):
        rows = [s for s in summaries if s["scenario"] == name]
        x = np.array([float(s["extra"][key]) for s in rows])
        y = np.array([s["success_rate"] for s in rows])
        low = np.array([s["wilson_95"][0] for s in rows])
        high = np.array([s["wilson_95"][1] for s in rows])
        ax.errorbar(x, 100 * y, yerr=100 * np.vstack([y - low, high - y]), marker="o", capsize=3, label=name)
    ax.axhline(95, color="grey", lw=0.8, ls="--", label="95 % success")
    for label, x in (marks or {}).items():
        ax.axvline(x, color="firebrick", lw=1.0, ls=":")
        ax.annotate(label, (x, 50), rotation=90, ha="right", va="center", fontsize=8, color="firebrick")
    from testbed.sweep.run import field_unit, labelled_with_unit

    ax.set_xlabel(labelled_with_unit(key, field_unit(key)))
    ax.set_ylabel("success rate, % (95 % Wilson)")
    ax.set_ylim(-2, 102)
    ax.set_title(f"success vs {key}, {summaries[0]['draws']} draws of '{summaries[0]['fault_set']}' each")
    ax.legend()
    fig.tight_layout()
    return fig


def parse_sweep(text: str) -> tuple[str, list]:
    """"KEY=V1,V2,..." → (key, [values]) with YAML values."""
    import yaml

    if "=" not in text:
        raise ScenarioError("--sweep", f"expected KEY.PATH=V1,V2,..., got {text!r}")
    key, values = text.split("=", 1)
    try:
        parsed = [yaml.safe_load(v) for v in values.split(",") if v.strip()]
    except yaml.YAMLError:
        raise ScenarioError("--sweep", f"cannot parse the values {values!r}") from None
    if not parsed:
        raise ScenarioError("--sweep", "needs at least one value")
    return key.strip(), parsed


def main_campaign(args) -> int:
    """The ``campaign`` subcommand: tables on stdout, campaign.json (+ plot) in --out. Every
    trial of every campaign is planned and checked before anything is written."""
    from testbed.scenario import parse_overrides, source_label

    overrides = parse_overrides(args.overrides)
    extra = {k: v for k, v in overrides.items() if k.startswith(PREFIX)}   # the fault set's parameters
    overrides = {k: v for k, v in overrides.items() if not k.startswith(PREFIX)}
    labels = [source_label(name) for name in args.scenario]
    scenarios = [load_scenario(name, overrides, backend=args.backend) for name in args.scenario]
    for flag, value, least in (("--draws", args.draws, 1), ("--workers", args.workers, 1), ("--blame", args.blame, 0)):
        if value < least:
            raise ScenarioError(flag, f"must be at least {least}, got {value}")
    sweep = parse_sweep(args.sweep) if args.sweep else None
    extras = [extra] if sweep is None else [{**extra, sweep[0]: v} for v in sweep[1]]
    # a swept key that is no field, a bad value, a draw that makes a trial invalid: refused here
    planned = [[plan_trials(scenario, args.draws, args.faults, e, source=label) for e in extras]
               for scenario, label in zip(scenarios, labels)]
    out = Path(args.out) if args.out else None
    if out is not None:
        if out.is_dir() and any(out.iterdir()):   # a campaign does not resume: never write over one
            raise ScenarioError("--out", f"{out}: already exists and is not empty; results are never overwritten")
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:   # a file in the way, a read-only mount
            raise ScenarioError("--out", f"{out}: cannot create the directory: {exc.strerror or exc}") from None
    summaries = []
    for scenario, trials_of in zip(scenarios, planned):
        progress = None if args.quiet else sys.stderr
        rows = [run_campaign(scenario, draws=args.draws, fault_set=args.faults, extra=e, workers=args.workers,
                             ray=args.ray, blame=args.blame, progress=progress, trials=trials)
                for e, trials in zip(extras, trials_of)]
        for row in rows:
            print(table(row) + "\n", flush=True)
        summaries += rows
        if out is not None:   # after each scenario, so a long campaign leaves what it has
            (out / "campaign.json").write_text(json.dumps(summaries, indent=2, default=_json_default) + "\n")
    if len(summaries) > 1:   # the per-campaign tables scrolled by: all of them side by side
        print("all campaigns:\n" + summary_table(summaries) + "\n", flush=True)
    if out is not None:
        (out / "campaign.json").write_text(json.dumps(summaries, indent=2, default=_json_default) + "\n")
        (out / "campaign.md").write_text("\n\n".join([summary_table(summaries)] + [table(s) for s in summaries]) + "\n")
        if sweep is not None:
            marks = {}
            if sweep[0] == f"{PREFIX}push.force":
                for scenario in scenarios:
                    if friction_limit_n(scenario) is not None:
                        marks[f"{scenario.name}: μ m g = {friction_limit_n(scenario):.1f} N"] = friction_limit_n(scenario)
            path = plot_sweep(summaries, sweep[0], out / f"success_vs_{sweep[0].replace('.', '_')}.png", marks)
            print(f"plot: {path}")
        print(f"results: {out}")
    return 0


def _json_default(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(type(value).__name__)
