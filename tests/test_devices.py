"""gyrocal devices: one section per kind, "none found" when empty, known pads named."""

import io

from app.cli import main
from app.commands.devices import list_hid_pads, render


def test_devices_command_runs_and_says_none_found(capsys):
    assert main(["devices"]) == 0
    out = capsys.readouterr().out
    for title in ("Serial ports:", "HID pads:", "I2C chips:"):
        assert title in out
    # this machine has no pads and no I2C bus nodes
    hid = out.split("HID pads:")[1].split("I2C chips:")[0]
    assert "none found" in hid
    assert "none found" in out.split("I2C chips:")[1]


def test_known_pads_are_named_and_unknown_hidden():
    entries = [
        {"vendor_id": 0x054C, "product_id": 0x05C4, "path": b"/dev/hidraw3", "product_string": "Wireless Controller"},
        {"vendor_id": 0x057E, "product_id": 0x2009, "path": b"/dev/hidraw4", "product_string": "Pro Controller"},
        {"vendor_id": 0x046D, "product_id": 0xC52B, "path": b"/dev/hidraw0", "product_string": "Unifying"},
    ]
    lines, why = list_hid_pads(lambda: entries)
    assert why is None
    assert lines == ["hid:ds4  Sony DualShock 4 (CUH-ZCT1) 054C:05C4 path /dev/hidraw3",
                     "hid:switch-pro  Nintendo Switch Pro Controller 057E:2009 path /dev/hidraw4"]
    all_lines, _ = list_hid_pads(lambda: entries, show_all=True)
    assert any("046D:C52B" in ln and "not supported" in ln for ln in all_lines)


def test_render_none_found_with_reason():
    buf = io.StringIO()
    render([("HID pads", [], "hid: the hidapi package cannot be imported"), ("Serial ports", ["serial:/dev/ttyACM0"], None)], buf)
    text = buf.getvalue()
    assert "HID pads:\n  none found (hid: the hidapi package cannot be imported)" in text
    assert "Serial ports:\n  serial:/dev/ttyACM0\n" in text
