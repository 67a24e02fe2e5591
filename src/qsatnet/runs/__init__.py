"""Runs: the SQLite store of every evaluation, the executors, and the drivers that tie them."""
