"""Contracts of the channel, the links, the tilt metric and the scenario's text forms (issue 18).

What the other unit files leave open: the channel's refusal messages name the limit broken;
the Gilbert–Elliott default burst of one message never loses two messages in a row; the
reports going up obey the range limit even on a lossless link; the tilt of a 180° turn about a
diagonal axis is π, not NaN, although 1 − 2 (x² + y²) rounds to just below −1 there; a
section's missing-parameter error names its kind, type and parameter, also for a Section whose
fields are not set yet; ``to_yaml`` folds long lines at 100 columns, not at yaml's 80.
"""

import math

import numpy as np
import pytest
import yaml

from controllers.communication import Channel, Links
from testbed.metrics import quaternion_tilt_rad
from testbed.scenario import Scenario, Section, scenario_from_dict

# ---------------------------------------------------------------- the channel


@pytest.mark.parametrize("kwargs, message", [
    (dict(model="markov"), r"^model must be one of \('bernoulli', 'gilbert_elliott'\), got 'markov'$"),
    (dict(delay_steps=-1), r"^delay_steps must be a whole number ≥ 0, got -1$"),
    (dict(delay_steps=2.5), r"^delay_steps must be a whole number ≥ 0, got 2\.5$"),
    (dict(loss=1.0, rng=np.random.default_rng(0)), r"^loss must be in \[0, 1\), got 1\.0$"),
    (dict(burst=0.5), r"^burst must be ≥ 1 message, got 0\.5$"),
    (dict(loss=0.1), r"^a lossy channel needs the run's random generator$"),
], ids=["model", "negative_delay", "fractional_delay", "loss_one", "short_burst", "no_generator"])
def test_the_channel_refusals_state_the_limit_and_the_value_given(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Channel(np.zeros(2), dt=0.1, **kwargs)


def _lost_steps(channel, steps):
    """(steps, m) True where this step's message did not arrive (delay 0: it arrives at once or never)."""
    lost = []
    for k in range(steps):
        received, age = channel.transmit(np.full(channel.num_links, float(k)))
        lost.append(received != k)
        assert np.array_equal(age > 0, received != k)
    return np.array(lost)


def test_the_gilbert_elliott_default_burst_is_one_message_so_no_two_losses_in_a_row():
    """burst = 1: the bad state is left with probability 1/burst = 1 after each lost message.

    With loss 0.4 the good → bad probability is 0.4 / (1 · 0.6) = 2/3, so losses are frequent;
    a burst of 2 (stay bad with 1/2) gives back-to-back losses in the same draws.
    """
    channel = Channel(np.zeros(6), dt=0.1, loss=0.4, model="gilbert_elliott", rng=np.random.default_rng(5))
    assert channel.burst == 1.0
    lost = _lost_steps(channel, 300)
    assert lost.mean() == pytest.approx(0.4, abs=0.05)     # 1800 messages: σ ≈ 0.012
    assert not (lost[1:] & lost[:-1]).any()
    longer = Channel(np.zeros(6), dt=0.1, loss=0.4, model="gilbert_elliott", burst=2.0,
                     rng=np.random.default_rng(5))
    lost = _lost_steps(longer, 300)
    assert (lost[1:] & lost[:-1]).any()


def test_reports_from_robots_out_of_range_do_not_reach_the_coordinator_on_a_lossless_link():
    """The range cut-off applies to the ρ_i going up as to the references coming down."""
    links = Links(np.zeros((3, 2)), np.zeros((3, 2)), dt=0.1, range_m=1.0)
    lengths = np.array([0.5, 1.0, 1.5])
    assert links.report([4.0, 5.0, 6.0], lengths).tolist() == [4.0, 5.0, 0.0]
    assert links.report([7.0, 8.0, 9.0], lengths).tolist() == [7.0, 8.0, 0.0]
    assert links.up.delivered_total == 4 and links.up.sent_total == 6
    assert links.report([1.0, 2.0, 3.0]).tolist() == [1.0, 2.0, 3.0]     # no lengths: no cut-off


# ---------------------------------------------------------------- tilt


def test_a_half_turn_about_a_diagonal_axis_tilts_by_pi_not_nan():
    """q = (√½, √½, 0, 0) turns the body z axis to −z. In floating point √½² = 0.5000000000000001,
    so 1 − 2 (x² + y²) is −1.0000000000000004: without the clip at −1, arccos gives NaN."""
    h = math.sqrt(0.5)
    assert 1.0 - 2.0 * (h * h + h * h) < -1.0              # the rounding the clip is there for
    tilt = quaternion_tilt_rad(np.array([[h, h, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 0.0]]))
    assert tilt.tolist() == [math.pi, 0.0, math.pi]


# ---------------------------------------------------------------- sections


def test_a_missing_section_parameter_is_named_with_the_kind_and_type():
    tracker = Scenario().tracker
    with pytest.raises(AttributeError, match=r"^tracker type 'paper' has no parameter 'bogus'$"):
        tracker.bogus
    safety = scenario_from_dict({"safety": {"type": "barrier", "boundary": [0, 0, 2, 2]}}).safety
    with pytest.raises(AttributeError, match=r"^safety type 'barrier' has no parameter 'epsilon'$"):
        safety.epsilon
    assert getattr(safety, "epsilon", 7) == 7 and not hasattr(tracker, "bogus")


def test_a_section_whose_fields_are_not_set_yet_still_answers_a_probe_with_attribute_error():
    """Made by ``__new__`` (as unpickling does before it sets the state) a Section has no
    ``kind``, ``type`` or ``params`` yet: a probe of a parameter must still be an AttributeError
    (hasattr / getattr with a default rely on it), with stand-ins for the kind and the type."""
    blank = Section.__new__(Section)
    with pytest.raises(AttributeError, match=r"^section type None has no parameter 'gamma'$"):
        blank.gamma
    assert not hasattr(blank, "gamma") and getattr(blank, "k", 3) == 3


# ---------------------------------------------------------------- to_yaml


def _description_lines(description: str) -> list[str]:
    text = Scenario(description=description).to_yaml()
    assert yaml.safe_load(text)["description"] == description        # folding never changes the value
    lines = text.split("\n")
    start = next(i for i, line in enumerate(lines) if line.startswith("description: "))
    end = next(i for i in range(start + 1, len(lines)) if not lines[i].startswith("  "))
    return lines[start:end]


def test_to_yaml_folds_lines_at_100_columns():
    """yaml breaks a plain scalar at a space once the column is past the width: a first word
    ending at column 100 stays on the line, one ending at column 101 sends the rest on."""
    prefix = len("description: ")
    at_100 = "x" * (100 - prefix) + " tail"
    assert _description_lines(at_100) == ["description: " + at_100]               # 105 characters, one line
    at_101 = "x" * (101 - prefix) + " tail"
    assert _description_lines(at_101) == ["description: " + "x" * (101 - prefix), "  tail"]


# ---------------------------------------------------------------- the log


def test_the_log_is_checkpointed_every_5_s_by_default_as_documented_and_as_run_passes_it_on():
    """README: "checkpointed every 5 s of wall time"; ``runner.run`` and ``--checkpoint`` default
    to 5 too, and a Logger made without the argument must agree with them."""
    import inspect

    from testbed.log import Logger
    from testbed.runner import run

    assert Logger(None).checkpoint_s == 5.0
    assert inspect.signature(run).parameters["checkpoint_s"].default == Logger(None).checkpoint_s
    assert Logger(None, checkpoint_s=2).checkpoint_s == 2.0
