"""Serial IMUs: WitMotion and BNO08x UART-RVC protocols and the attitude driver.

Layers (STYLE §1): :mod:`~drivers.imu.witmotion` and :mod:`~drivers.imu.bno08x_rvc` are
pure wire-and-meaning modules (``encode``, ``parse``); :mod:`~drivers.imu.mounting` turns
the sensor's attitude into the body's; :mod:`~drivers.imu.reader` owns the serial port.
"""

from drivers.imu.reader import PROTOCOLS, ImuCounters, ImuReader, ImuSample

__all__ = ["PROTOCOLS", "ImuCounters", "ImuReader", "ImuSample"]
