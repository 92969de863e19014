"""Benchmarks: env step throughput, per-decision sampler latency, evaluation throughput (``fpg-gym bench``)."""
