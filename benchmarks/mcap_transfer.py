"""``python -m benchmarks.mcap_transfer [ROUNDS]``: where ``recorder.mcap``'s extra loop time
comes from (docs/logs.md, "Cost"). 100 kinematic robots; blocks of two flushes, four variants
stepped in rotating order in one process: plain; mcap (the recorder as shipped); drain (the same
hand-over and sender thread, nothing sent down the pipe, the writer idle); spin (plain while
another process spins on the other core). Prints wall and the process's CPU per block as medians
of the ratios to plain. A diagnosis, not a section of ``python -m benchmarks``."""

import multiprocessing as mp
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import testbed.interop.mcap as M
from benchmarks.bench_interop import _sim
from benchmarks.sections import _grid_scenario
from testbed import build
from testbed.interop.pipe import send
from testbed.log import Logger
from testbed.scenario import scenario_from_dict


def spinner(flag):
    while flag.value >= 0:
        if flag.value == 1:
            x = 0
            for _ in range(10000): x += 1
        else:
            time.sleep(0.001)

class Drain(M.McapRecorder):
    def _send_all(self):
        while True:
            m = self._queue.get()
            if m is None:
                send(self._data, None); return

if __name__ == '__main__':
    flag = mp.Value('i', 0)
    sp = mp.Process(target=spinner, args=(flag,)); sp.start()
    sc = scenario_from_dict(_grid_scenario(100, "kinematic", 30))
    tmp = Path(tempfile.mkdtemp())
    variants = {'plain': None, 'mcap': M.McapRecorder, 'drain': Drain, 'spin': None}
    runs = {}
    for name, cls in variants.items():
        setup = build.prepare(sc); sim = _sim(setup)
        d = tmp / name; d.mkdir()
        lg = Logger(setup, d / 'log.npz', checkpoint_s=1.0)
        obs = [lg] + ([cls(setup, d, lg)] if cls else [])
        for o in obs: o.on_start(sim)
        runs[name] = (sim, obs)
        if cls:
            flush = obs[1].flush_steps
            for _ in range(flush - 1):
                st = sim.step(); [o.on_step(st) for o in obs]
    B = 2 * flush
    names = list(variants)
    wall = {k: [] for k in names}; cpu = {k: [] for k in names}
    K = int(sys.argv[1]) if len(sys.argv) > 1 else 40
    for k in range(K):
        order = names[k % 4:] + names[:k % 4]
        for name in order:
            sim, obs = runs[name]
            if name == 'spin':
                flag.value = 1; time.sleep(0.02)
            w0, c0 = time.perf_counter(), time.process_time()
            for _ in range(B):
                st = sim.step()
                for o in obs: o.on_step(st)
            w1, c1 = time.perf_counter(), time.process_time()
            if name == 'spin':
                flag.value = 0
            wall[name].append(w1 - w0); cpu[name].append(c1 - c0)
            time.sleep(0.03)   # let the writer finish the block's flushes before the next block
    flag.value = -1; sp.join()
    print(f"load {os.getloadavg()[0]:.1f}, {K} rounds of {B}-step blocks")
    for name in names:
        rw = np.array(wall[name]) / np.array(wall['plain']); rc = np.array(cpu[name]) / np.array(cpu['plain'])
        print(f"{name:6s} wall {1e6*np.mean(wall[name])/B:6.1f} us/step median {100*(np.median(rw)-1):+5.1f} % "
              f"(q {100*(np.percentile(rw,25)-1):+.1f}/{100*(np.percentile(rw,75)-1):+.1f}); cpu median {100*(np.median(rc)-1):+5.1f} %")
