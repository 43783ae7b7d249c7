"""The gyrocal commands, one module each (``gyrocal NAME`` runs ``app.commands.NAME``; ``app.cli``
lists them). A command module has ``add_arguments(parser)`` and ``run(args) -> exit status``.

No command imports another: what several commands share is in ``args`` (argument types, option
groups and the calibrator configuration they give) and ``inputs`` (reading an input recording and
its static reference). The commands sit on top of the rest of ``app/``; nothing below imports them.
"""
