"""``subopt envelope``: the safe operating envelope of a casualty (docs/envelopes.md). For every
point of two axes (initial depth and speed, say) the largest casualty (a breach's area, a
jam's angle) from which each recovery procedure still brings the boat to its stop depth within
its limits, found by bisection on the sweep's Dask engine."""
