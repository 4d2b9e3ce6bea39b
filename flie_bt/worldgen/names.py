"""The generator's family names and seed range, importable without the generator (the CLI's parser)."""

FAMILY_NAMES = ("block", "l_shape", "u_shape", "t_shape", "hall", "wall", "low", "tower")
MAX_SEED = 2**31 - 1
