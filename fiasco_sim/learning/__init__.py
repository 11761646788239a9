"""Learning on plain numpy arrays: cluster space, FIASco, baselines, ACS strategies. No MuJoCo."""
