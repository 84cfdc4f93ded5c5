"""Data collection: profiles, corpus manifests, LeRobot v3.0 files, and the collection driver."""
