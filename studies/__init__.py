"""One module per question; each writes its results into the folder of its own name beside it."""
