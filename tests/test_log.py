"""The run log: every step's values land in their row, across block boundaries, atomically saved."""

import numpy as np

from testbed import build
from testbed.log import Logger, load_log
from testbed.loop import Simulation
from testbed.scenario import load_scenario


def test_rows_across_block_boundaries_hold_each_steps_values(tmp_path):
    setup = build.prepare(load_scenario("paper_fig2"))
    sim = Simulation(build.make_world(setup), setup.coordinator, setup.tracker, np.random.default_rng(0))
    logger = Logger(setup, tmp_path / "log.npz")
    logger.on_start(sim)
    logger._block_rows = logger._filled = 7      # small blocks: 50 steps span 8 of them
    steps = []
    for _ in range(50):
        step = sim.step()
        logger.on_step(step)
        steps.append(step)
    logger.save()
    for log in (logger.arrays(), load_log(tmp_path / "log.npz")):
        assert len(log["t"]) == 50
        assert np.array_equal(log["t"], [s.t for s in steps])
        assert np.array_equal(log["pose"], np.array([s.truth.pose for s in steps]))
        assert np.array_equal(log["rho"], np.array([s.rho for s in steps]))
        assert np.array_equal(log["reference"], np.array([s.reference.position for s in steps]))
        # derived columns are computed from the logged poses
        expected = [setup.formation.shape_error(s.truth.position) for s in steps]
        assert np.allclose(log["shape_error"], expected, rtol=0, atol=1e-12)
        assert np.allclose(log["clearance"], [setup.tracker.clearance(s.truth.position).min(axis=1) for s in steps])
    assert not (tmp_path / "log.npz.tmp").exists()


def test_an_empty_log_has_every_column_with_zero_rows():
    setup = build.prepare(load_scenario("paper_fig2"))
    sim = Simulation(build.make_world(setup), setup.coordinator, setup.tracker, np.random.default_rng(0))
    logger = Logger(setup)
    logger.on_start(sim)
    log = logger.arrays()
    assert log["pose"].shape == (0, 3, 3) and log["t"].shape == (0,) and log["shape_error"].shape == (0,)


def test_a_checkpoint_appends_only_the_new_rows_and_load_log_joins_the_chunks(tmp_path):
    setup = build.prepare(load_scenario("paper_fig2"))
    sim = Simulation(build.make_world(setup), setup.coordinator, setup.tracker, np.random.default_rng(0))
    logger = Logger(setup, tmp_path / "log.npz", checkpoint_s=1e9)   # checkpoints only when asked
    logger.on_start(sim)
    for _ in range(30):
        logger.on_step(sim.step())
    logger.checkpoint()
    first = (tmp_path / "log.parts" / "00000.npz").read_bytes()
    for _ in range(12):
        logger.on_step(sim.step())
    logger.checkpoint()
    chunks = sorted((tmp_path / "log.parts").iterdir())
    assert [p.name for p in chunks] == ["00000.npz", "00001.npz"]
    assert chunks[0].read_bytes() == first                      # the old chunk was not rewritten
    with np.load(chunks[1]) as second:
        assert len(second["t"]) == 12                           # only the new rows
    # a killed run leaves only the chunks: load_log reads them as the log so far
    assert not (tmp_path / "log.npz").exists()
    joined, whole = load_log(tmp_path / "log.npz"), logger.arrays()
    assert joined.keys() == whole.keys()
    assert all(np.array_equal(joined[k], whole[k]) for k in whole)
    # the end of the run joins them into log.npz and removes them
    logger.on_end(sim, None)
    assert not (tmp_path / "log.parts").exists()
    final = load_log(tmp_path / "log.npz")
    assert all(np.array_equal(final[k], whole[k]) for k in whole)


def test_the_log_is_checkpointed_every_5_s_by_default_as_documented_and_as_run_passes_it_on():
    """README: "checkpointed every 5 s of wall time"; ``runner.run`` and ``--checkpoint`` default
    to 5 too, and a Logger made without the argument must agree with them."""
    import inspect

    from testbed.log import Logger
    from testbed.runner import run

    assert Logger(None).checkpoint_s == 5.0
    assert inspect.signature(run).parameters["checkpoint_s"].default == Logger(None).checkpoint_s
    assert Logger(None, checkpoint_s=2).checkpoint_s == 2.0
