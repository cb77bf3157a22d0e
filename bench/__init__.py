"""The runner side: the benchmark matrix and its resumable runner, the
tasks and executors, writing one result folder, the accuracy baseline and
check, the stability suite, provenance, and the studies run by ``penumbra
study`` (``bench.studies``). The results format it writes is ``results``; the
command line on top is ``cli``."""
