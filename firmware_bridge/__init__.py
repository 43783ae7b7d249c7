"""The dev-board bridge: wire protocol (PROTOCOL.md), its pure Python codec (codec.py), the reference
firmware in portable C (c/) and shared byte-exact test vectors (vectors/, gen_vectors.py). It imports
nothing else of gyrocal. The host side lives in ``drivers``: the serial source that decodes it
(``drivers.serial.bridge``) and the virtual dev board behind ``emu:bridge`` (the C firmware built for
the host, on a pseudo-terminal: ``drivers.emul.serial_virtual_board``).
"""
