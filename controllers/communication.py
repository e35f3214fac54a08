"""The communication channel between each robot and the coordinator: delay, loss, range.

One ``Channel`` carries one kind of message over m links (link i: robot i ↔ the coordinator),
one message per link per control step. A message sent at step k

* is lost with probability ``loss`` — independently (``model="bernoulli"``), or in bursts
  (``model="gilbert_elliott"``: a two-state Markov chain per link, good → bad with
  probability p, bad → good with 1 / ``burst``, every message lost in the bad state and none
  in the good one; p = loss / (burst (1 − loss)) makes the long-run loss rate ``loss`` and
  the mean burst ``burst`` messages — Gilbert 1960, Elliott 1963);
* is lost when the link is longer than ``range_m`` at sending time;
* otherwise arrives ``delay_steps`` control steps later (a fixed latency).

The receiver keeps the last value it got and its age (s since that value was *sent*); until
anything has arrived it holds the ``initial`` value, aged from t = 0. Every random draw comes
from the Generator passed in (the run's one), in a fixed order: one draw of m numbers per step
when ``loss > 0``, none otherwise.
"""

from __future__ import annotations

import numpy as np

MODELS = ("bernoulli", "gilbert_elliott")


class Channel:
    """m links with a fixed delay, random loss and a range limit (see the module docstring).

    Args:
        initial: (m, ...) what each receiver holds before the first arrival.
        dt: control period, s (ages are in s).
        delay_steps: latency in whole control steps (≥ 0).
        loss: probability a message is lost, in [0, 1).
        model: "bernoulli" | "gilbert_elliott".
        burst: Gilbert–Elliott mean burst length, messages (≥ 1).
        range_m: links longer than this drop their message (None: unlimited).
        rng: the run's numpy Generator.
    """

    def __init__(self, initial: np.ndarray, *, dt: float, delay_steps: int = 0, loss: float = 0.0,
                 model: str = "bernoulli", burst: float = 1.0, range_m: float | None = None,
                 rng: np.random.Generator | None = None):
        if model not in MODELS:
            raise ValueError(f"model must be one of {MODELS}, got {model!r}")
        if delay_steps < 0 or int(delay_steps) != delay_steps:
            raise ValueError(f"delay_steps must be a whole number ≥ 0, got {delay_steps}")
        if not 0.0 <= loss < 1.0:
            raise ValueError(f"loss must be in [0, 1), got {loss}")
        if burst < 1.0:
            raise ValueError(f"burst must be ≥ 1 message, got {burst}")
        if loss > 0 and rng is None:
            raise ValueError("a lossy channel needs the run's random generator")
        self.held = np.array(initial, dtype=float)
        m = len(self.held)
        self.num_links = m
        self.dt = float(dt)
        self.delay_steps = int(delay_steps)
        self.loss = float(loss)
        self.model = model
        self.burst = float(burst)
        self.range_m = None if range_m is None else float(range_m)
        self.rng = rng
        self._sent_step = np.zeros(m, dtype=np.int64)    # when the held value was sent
        self._in_flight: list[tuple[int, np.ndarray, np.ndarray]] = []   # (sent step, values, delivered)
        self._bad = np.zeros(m, dtype=bool)              # Gilbert–Elliott state per link
        self._step = 0
        self.delivered_total = 0
        self.sent_total = 0

    @property
    def perfect(self) -> bool:
        return self.delay_steps == 0 and self.loss == 0.0 and self.range_m is None

    def _delivered(self, link_length_m: np.ndarray | None) -> np.ndarray:
        m = self.num_links
        ok = np.ones(m, dtype=bool)
        if self.loss > 0:
            u = self.rng.random(m)
            if self.model == "bernoulli":
                ok = u >= self.loss
            else:
                to_bad = self.loss / (self.burst * (1.0 - self.loss))
                # the state for this message: leave bad with 1/burst, enter it with to_bad
                self._bad = np.where(self._bad, u >= 1.0 / self.burst, u < to_bad)
                ok = ~self._bad
        if self.range_m is not None and link_length_m is not None:
            ok &= np.asarray(link_length_m, dtype=float) <= self.range_m
        return ok

    def transmit(self, values: np.ndarray, link_length_m: np.ndarray | None = None):
        """Send this step's ``values`` (m, ...) over every link; returns (received (m, ...), age_s (m,)).

        ``received`` is what each receiver holds after this step's arrivals. A perfect channel
        returns ``values`` itself.
        """
        k = self._step
        self._step += 1
        self.sent_total += self.num_links
        if self.perfect:
            self.held = values
            self._sent_step[:] = k
            self.delivered_total += self.num_links
            return values, np.zeros(self.num_links)
        ok = self._delivered(link_length_m)
        self._in_flight.append((k, np.array(values, dtype=float), ok))
        while self._in_flight and self._in_flight[0][0] <= k - self.delay_steps:
            sent, vals, arrived = self._in_flight.pop(0)
            if arrived.any():
                self.held = self.held.copy()
                self.held[arrived] = vals[arrived]
                self._sent_step[arrived] = sent
                self.delivered_total += int(arrived.sum())
        return self.held, (k - self._sent_step) * self.dt


def delay_steps(delay_s: float, dt: float) -> int:
    """A delay in s as whole control steps (nearest; the channel delivers once per step)."""
    return int(round(float(delay_s) / float(dt)))


class Links:
    """Robots ↔ coordinator: ρ_i reports go up, references (x_id, ẋ_id) come down.

    Two ``Channel``s with the same settings, drawn in a fixed order each step (up, then down).
    ``reference`` holds what each robot last received: (m, 4) x_id, ẋ_id; ``age_s`` its age.
    """

    def __init__(self, initial_position: np.ndarray, initial_velocity: np.ndarray, *, dt: float, **channel):
        initial_position = np.asarray(initial_position, dtype=float)
        m = len(initial_position)
        self.up = Channel(np.zeros(m), dt=dt, **channel)
        self.down = Channel(np.hstack([initial_position, np.asarray(initial_velocity, dtype=float)]), dt=dt, **channel)
        self.age_s = np.zeros(m)

    @property
    def reference_position(self) -> np.ndarray:
        return self.down.held[:, :2]

    def report(self, rho: np.ndarray, link_length_m: np.ndarray | None = None) -> np.ndarray:
        """The ρ_i the coordinator holds after this step's reports."""
        received, _ = self.up.transmit(np.asarray(rho, dtype=float), link_length_m)
        return received

    def broadcast(self, position: np.ndarray, velocity: np.ndarray, link_length_m: np.ndarray | None = None):
        """The (x_id, ẋ_id) each robot holds after this step's broadcast, and their age (s)."""
        received, self.age_s = self.down.transmit(np.hstack([position, velocity]), link_length_m)
        return received[:, :2], received[:, 2:], self.age_s
