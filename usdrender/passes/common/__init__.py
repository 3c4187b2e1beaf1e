"""Building blocks the built-in passes share; each takes the pass context it runs in."""
