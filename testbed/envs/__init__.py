"""Learning environments over the testbed (the ``[rl]`` extra: gymnasium, pettingzoo).

* ``FormationEnv`` — Gymnasium: one agent commands the whole team, on any backend;
  ``gymnasium.make("formation_testbed/Formation-v0", scenario=..., backend=..., overrides={...})``.
* ``parallel_env(scenario=..., backend=..., overrides={...})`` — PettingZoo ``ParallelEnv``:
  one agent per robot, sharing the team's reward.
* ``FormationVectorEnv`` — Gymnasium vector env over the batched kinematic backend
  (``testbed.envs.batched``): B copies as one array program.

Observations, actions and rewards: ``testbed.envs.observe``. The environment id is registered
when this package is imported, and through the ``gymnasium.envs`` entry point of the package,
so ``gymnasium.make`` finds it without the import.
"""

from __future__ import annotations

ENV_ID = "formation_testbed/Formation-v0"


def register_envs() -> None:
    """Register ``formation_testbed/Formation-v0`` with Gymnasium (the entry point group's hook)."""
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="testbed.envs.formation:FormationEnv",
                           vector_entry_point="testbed.envs.vector:make_vector")


def parallel_env(scenario=None, backend=None, overrides=None, **kwargs):
    """A PettingZoo ``ParallelEnv`` with one agent per robot; see ``testbed.envs.parallel``."""
    from testbed.envs.parallel import FormationParallelEnv

    return FormationParallelEnv(scenario=scenario, backend=backend, overrides=overrides, **kwargs)


def __getattr__(name):
    if name == "FormationEnv":
        from testbed.envs.formation import FormationEnv

        return FormationEnv
    if name == "FormationVectorEnv":
        from testbed.envs.vector import FormationVectorEnv

        return FormationVectorEnv
    raise AttributeError(name)


try:
    register_envs()
except ImportError:   # without gymnasium the batched backend still works; the environments need the [rl] extra
    pass
