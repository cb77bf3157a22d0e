"""The runner side: the benchmark matrix and its resumable runner, the
tasks and executors, writing one result folder, the accuracy baseline and
check, the stability suite, provenance, and stand-alone benchmark scripts
(``bench.benchmarks``). The results format it writes is ``results``; the
command line on top is ``cli``."""
