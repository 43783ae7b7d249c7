"""HID game pads with IMUs over hidapi: DualShock 4, DualSense, Switch Pro Controller.

Layers (the python-can split): ``transport`` moves reports (hidapi ``hid.device`` or an emulator's fake
of it), ``playstation`` / ``switch`` hold the report layouts, calibration math and pure report parsers,
``source`` turns a pad into a :class:`drivers.source.Source`. ``import drivers.hid`` never imports
``hid``; the backend is loaded when a device is opened.
"""

from .ids import KNOWN_PADS, PadId, pad_for_vid_pid

__all__ = ["KNOWN_PADS", "PadId", "pad_for_vid_pid"]
