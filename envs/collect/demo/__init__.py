"""Small demonstration datasets outside the benchmark's corpus (``bench mix``'s examples)."""
