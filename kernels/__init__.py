"""Device side of warpanim: every @wp.kernel and @wp.func, one module per domain.

Kernel modules import nothing from the host package; each compiles on first
use, so they stay small. Folders mirror the host package (``kernels/sim/rigid/contact.py``
beside ``warpanim/sim/rigid/contact.py``).
"""
