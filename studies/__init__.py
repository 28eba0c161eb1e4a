"""One module per question (``python -m studies.NAME``); each keeps its grids and results in the folder of its own name beside it."""
