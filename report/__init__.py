"""The results pages' writers (``python -m report`` writes them all) and the statistics they use; they read committed JSON only."""
