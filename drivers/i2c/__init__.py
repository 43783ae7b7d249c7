"""I2C IMUs and magnetometers on a Linux bus (smbus2) or on the register-level emulators.

One module per concern: ``transport`` moves register bytes (smbus2 block reads up to 32 bytes,
``i2c_rdwr`` above), one module per chip holds its register map as data, its configuration writes and a
pure, vectorised decoder, ``timestamps`` back-dates FIFO batches, ``source`` turns an IMU (and an
optional magnetometer) into ``ImuSample``s, ``scan`` probes ``/dev/i2c-*`` for known chips.

Nothing here imports smbus2 at import time: the hardware path imports it only when it opens a bus.
"""
