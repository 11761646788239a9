"""Navigation on plain numpy arrays (plus OMPL): potential field, grids, A*, planners. No MuJoCo."""
