"""The runner side: the CLI, the benchmark matrix and its resumable runner,
metrics, the result store, the accuracy baseline and check, the stability
suite, provenance, and stand-alone benchmark scripts (``bench.benchmarks``)."""
