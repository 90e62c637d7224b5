"""Benchmarks: commands that print a table, then (with --json) one JSON line."""
