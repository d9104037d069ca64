"""Data assimilation: the observation operator (numpy only, no torch)."""
