"""Throughput and sample-efficiency benchmarks; results/ holds their JSON records."""
