"""The built-in factories of the baselines: ``type: kanayama`` and ``type: proportional`` for the
tracker, ``type: leader_follower`` for the coordinator. The laws are in controllers/ (plain numpy,
each citing its source); here their keyword parameters become the sections' fields, with the
defaults and why they are what they are.

Both trackers take the paper tracker's ``obstacle_distance`` and ``obstacle_brake`` with the same
defaults and add the same eq. (1) term (``controllers.avoidance``), so a sweep over
``tracker.type`` on a scenario with obstacles compares tracking laws, not "avoids" with "does not".
"""

from __future__ import annotations

from typing import Annotated

from controllers.avoidance import from_context
from controllers.kanayama import Kanayama
from controllers.leader_follower import LeaderFollower
from controllers.proportional import Proportional
from testbed.registry import Context, Param

OBSTACLE_DISTANCE = Param("d_OA of the paper's eq. (1) obstacle term, added to this law", "m", "nonnegative")
OBSTACLE_BRAKE = Param("slow approach to obstacles within d_OA (as the paper tracker's)")


def kanayama_tracker(
    *,
    k_x: Annotated[float, Param("K_x in v = v_r cos e_θ + K_x e_x (Kanayama et al. 1990)", "1/s", "positive")] = 2.0,
    k_y: Annotated[float, Param("K_y in ω = ω_r + v_r (K_y e_y + K_θ sin e_θ)", "1/m²", "positive")] = 400.0,
    k_theta: Annotated[float, Param("K_θ in ω = ω_r + v_r (K_y e_y + K_θ sin e_θ)", "1/m", "positive")] = 40.0,
    obstacle_distance: Annotated[float, OBSTACLE_DISTANCE] = 0.6,
    obstacle_brake: Annotated[bool, OBSTACLE_BRAKE] = True,
    context: Context,
) -> Kanayama:
    """Kanayama et al. 1990 (``controllers.kanayama``).

    Defaults: linearized about a straight reference at speed v_r, e_y and e_θ obey
    s² + v_r K_θ s + v_r² K_y = 0; K_θ = 2√K_y makes it critically damped, and K_y = 400 puts the
    double pole at −4 /s for the testbed's 0.2 m/s leader (−10 /s at 0.5 m/s, still a fifth of the
    48 Hz control rate). That is stiffer than tracking alone needs, on purpose: the heading
    feedback v_r K_θ sin e_θ must hold its own against eq. (1)'s obstacle term, or the obstacle on
    paper_fig2's path turns robot 0 round (where sin e_θ = 0 gives no feedback), its reference is
    then behind it, and it stalls reversing against the brake — what K_y = 25, K_θ = 10 do.
    """
    return Kanayama(k_x=k_x, k_y=k_y, k_theta=k_theta, control_dt=context.control_dt,
                    obstacle_term=from_context(context, obstacle_distance, obstacle_brake))


def proportional_tracker(
    *,
    gain: Annotated[float, Param("K in u = ẋ_r + K (x_r − x), the wanted velocity", "1/s", "positive")] = 2.0,
    lookahead: Annotated[float, Param("b: ω = u · (−sin θ, cos θ) / b turns a point b ahead onto u", "m",
                                      "positive")] = 0.01,
    obstacle_distance: Annotated[float, OBSTACLE_DISTANCE] = 0.6,
    obstacle_brake: Annotated[bool, OBSTACLE_BRAKE] = True,
    context: Context,
) -> Proportional:
    """Proportional + feed-forward through a look-ahead point (``controllers.proportional``).

    b = 1 cm: a fifth of the default completion tolerance (5 cm), for the residual of about b the
    law leaves when the reference stands still; ω = ‖u‖/b stays within the robots' turn-rate limit
    for errors up to a few cm (the testbed saturates the rest).
    """
    return Proportional(gain=gain, lookahead=lookahead,
                        obstacle_term=from_context(context, obstacle_distance, obstacle_brake))


def leader_follower_coordinator(
    *,
    c0: Annotated[float, Param("the lead robot's constant speed along the path (it never waits)", "m/s",
                               "positive")] = 0.2,
    leader: Annotated[int, Param("index of the lead robot (the others keep l, ψ to it)")] = 0,
    chain: Annotated[bool, Param("each follower follows its neighbour towards the lead robot instead")] = False,
    context: Context,
) -> LeaderFollower:
    """Desai, Ostrowski & Kumar 2001 l–ψ leader–follower (``controllers.leader_follower``).

    c0 = 0.2 m/s: the paper coordinator's default leader speed, so the two differ in whether the
    leader waits, not in how fast it goes.
    """
    return LeaderFollower(context.formation, context.path, context.offsets, frame=context.frame, c0=c0,
                          leader=leader, chain=chain)
