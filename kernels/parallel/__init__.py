"""The native worker loop of ``warpanim.parallel`` (CPU launches split over threads)."""
