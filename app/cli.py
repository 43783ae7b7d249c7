"""The gyrocal command line. Each command lives in its own module ``app.commands.<name>``."""

from __future__ import annotations

import argparse
import importlib
import sys

from drivers.errors import GyrocalError

COMMANDS = {
    "replay": "Run the calibrator over a recording (gyrocal CSV, MCAP, or a published format).",
    "validate": "Compare the bias learned while walking with a static reference period.",
    "simulate": "Write a simulated walk (gyrocal CSV plus a truth file).",
    "live": "Calibrate live from a device URI.",
    "record": "Record a device headless to MCAP.",
    "recover": "Rewrite a crashed (truncated) MCAP recording with its index.",
    "devices": "List serial ports, HID devices and I2C chips that gyrocal knows.",
    "demo": "The whole app on the built-in virtual dev board.",
    "compare": "Run gyrocal and other calibrators side by side on one recording.",
    "convert": "Convert between gyrocal CSV and MCAP (or import a published format).",
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="gyrocal", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, help_text in COMMANDS.items():
        try:
            module = importlib.import_module(f"app.commands.{name}")
        except ModuleNotFoundError as err:
            if err.name != f"app.commands.{name}":
                raise
            continue
        p = sub.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except GyrocalError as err:
        print(f"gyrocal {args.command}: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
