"""The device error tree shared by every driver.

::

    DeviceError                      any device fault raised outside the control tick
     ├── DeviceNotAvailableError     the port or bus cannot be opened (wrong path, no
     │                               permission, adapter unplugged)
     ├── DeviceInitError             opened, but the device did not come up as described
     │                               (servo ID absent at scan, motor refused motor mode)
     ├── DeviceIOError (OSError)     reading or writing the transport failed mid-run
     │                               (USB adapter removed, CAN bus-off, ENOBUFS)
     └── DeviceTimeoutError          a request that must be answered was not
         (TimeoutError)              (bring-up read, EEPROM write verify, zeroing)

Inside the control tick drivers never raise for device faults: they report them as
status values (per-device health) that the service's fault policy reads. Exceptions of
the transport libraries are translated only at the driver edge, ``raise ... from err``.
"""

from __future__ import annotations


class DeviceError(Exception):
    """Base of every device fault raised by a gaitd driver."""


class DeviceNotAvailableError(DeviceError):
    """The port or bus could not be opened."""


class DeviceInitError(DeviceError):
    """The device was reached but did not come up as the robot description says."""


class DeviceIOError(DeviceError, OSError):
    """The transport failed while in use."""


class DeviceTimeoutError(DeviceError, TimeoutError):
    """A request that must be answered was not answered in time."""
