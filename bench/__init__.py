"""Knotwork's benchmarks: ours against the peers, side by side in one process."""
