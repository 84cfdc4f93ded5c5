"""One module per task; each registers itself with ``envs.registry.register``."""
