"""Throughput and quality benchmarks (`make bench`). Not tests: they print tables."""
