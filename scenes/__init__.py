"""Runnable scenes; each module has ``Config`` and ``build(cfg) -> Scene``."""
