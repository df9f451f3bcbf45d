"""Urban cargo delivery: city meshes, FCL collision checks of a quadrotor with a slung load, and
3-D roadmaps over the cargo_prm core."""
