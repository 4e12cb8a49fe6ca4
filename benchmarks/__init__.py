"""rigkit benchmarks: ``python -m benchmarks [--quick] [--json PATH] [--only SUBSTRING]``.

Each ``benchmarks/bench_*.py`` module defines ``run(quick: bool) -> list[Record]``.
A record's ``ratio`` is our time divided by a reference's time measured in the same
run (lower is better); ``goal`` is the ratio we aim for (None when the figure is
only reported).
"""
