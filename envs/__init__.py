"""PyramidBench simulator side: tasks, scripted experts, data collection."""
