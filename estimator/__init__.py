"""gyrocal's estimator: pure computation (numpy, filterpy), no I/O, no threads, no clocks.

Given the same samples it gives the same result, bit for bit.
"""
