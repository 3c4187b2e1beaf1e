"""`python -m usdrender`: the same program as the `usdrender` command."""

# ruff: noqa: E402  (the signal handlers go in before the other imports)
from usdrender import signals

signals.install()  # first: a signal while the rest imports exits 128 + n with one line

from usdrender.cli import main

main()
