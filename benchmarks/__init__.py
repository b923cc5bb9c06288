"""spacebot's speed against the peers: `python -m benchmarks.run` (make bench).

Not installed with spacebot; run from the repository root.
"""
