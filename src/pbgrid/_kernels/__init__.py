"""Numba kernels: arrays and numbers only, nothing about plates or files."""
