"""Compiled kernels (numba).  Nothing here raises: every kernel returns an
integer code from :mod:`shooting.kernels.codes`."""
