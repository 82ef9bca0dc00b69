"""Run `nsa-cosim campaign` and `nsa-cosim verify` on a Ray cluster.

One Ray task per shard (`nsa-cosim ... --shard K/N --json`), retried when its worker dies,
progress on stderr as shards finish; the partial results are gathered, written to a work
directory and merged with `nsa-cosim merge`, whose output (stdout, exit status, the `--out`
files) is exactly the unsharded run's. See `driver.py` and the book's page
`docs/src/guide/shards-and-ray.md`.
"""

from .driver import main, run, find_binary

__all__ = ["main", "run", "find_binary"]
