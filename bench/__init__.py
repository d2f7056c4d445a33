"""quadpath's benchmarks: run each as a module from the repository root, e.g.
``python -m bench.report`` (`make bench`), ``python -m bench.compare`` (`make compare`),
``python -m bench.bench_campaign``, ``python -m bench.bench_simulation``, ``python -m bench.bench_derive``."""
