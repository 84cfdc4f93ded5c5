"""Torch policies for PyramidBench: data loading, models, the step-wise trainer driven by the Rust
scheduler, exported evaluation policies and the proxy quality score (paper section 4.1)."""
