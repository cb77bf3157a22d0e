"""General infrastructure with nothing about shadows in it, below every
other package: atomic file writes and locks (``infra.atomic``), the
repository's root (``infra.paths``), hashes of the code behind a number
(``infra.code_hash``) and the progress display (``infra.progress``)."""
