"""Running PyramidBench units on a Ray cluster (the driver `bench --executor ray` starts)."""
