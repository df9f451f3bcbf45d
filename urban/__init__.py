"""Urban cargo delivery: city meshes, FCL collision checks of a quadrotor with a slung load, and
3-D roadmaps over the cargo_prm core.

Importing the package registers the swing-free task ``cargo_prm/SwingFreeCargo-v0`` with
gymnasium (the env itself, :mod:`urban.swingfree_env`, loads only when made)."""

ENV_ID = "cargo_prm/SwingFreeCargo-v0"


def _register() -> None:
    try:
        import gymnasium as gym
    except ImportError:  # pragma: no cover - gymnasium is a declared dependency
        return
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="urban.swingfree_env:SwingFreeCargoEnv")


_register()
