"""The results pages' writers and the statistics they use; they read committed JSON only."""
