"""Benchmarks and reference solvers (OR-Tools, optional ``bench`` extra)."""
