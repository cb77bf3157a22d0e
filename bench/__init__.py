"""The runner side: CLI, result files, and (later) the benchmark matrix."""
