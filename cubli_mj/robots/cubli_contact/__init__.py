"""The Cubli on a real floor (robot ``cubli-contact``): the cube as a free body with a box collision geometry on a
floor plane with friction, built from the same ``models/cubli.toml`` as the pivot model."""
