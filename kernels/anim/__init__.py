"""Animation kernels: channel evaluation, pose blending, state machines."""
