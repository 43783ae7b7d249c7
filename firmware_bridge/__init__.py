"""The dev-board bridge: wire protocol (PROTOCOL.md), its pure Python codec (codec.py), the reference
firmware in portable C (c/), shared byte-exact test vectors (vectors/), and the virtual dev board
(virtual_board.py: the C firmware built for the host, on a pseudo-terminal) behind ``emu:bridge``.
"""
