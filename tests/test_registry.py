import pytest

from drivers.errors import DeviceError, InputFormatError
from drivers.registry import EMULATORS, parse_uri


def test_parse_uri_splits_options():
    uri = parse_uri("serial:/dev/ttyACM0?baud=921600&protocol=bridge")
    assert uri.scheme == "serial"
    assert uri.target == "/dev/ttyACM0"
    assert uri.options == {"baud": "921600", "protocol": "bridge"}


@pytest.mark.parametrize("text", ["", "nonsense", "tcp:1.2.3.4", "serial:"])
def test_bad_uri_names_itself(text):
    with pytest.raises(DeviceError, match=repr(text)):
        parse_uri(text)


def test_issue_emulator_names_are_registered():
    for name in ["mpu6050", "mpu9250", "icm20948", "icm42688", "lsm6dsox+lis3mdl", "bmi160",
                 "mpu6050+qmc5883l", "mpu6050+hmc5883l", "ds4", "dualsense", "switch-pro",
                 "witmotion", "bridge"]:
        assert name in EMULATORS


def test_input_format_error_names_file_and_line():
    err = InputFormatError("walk.csv", "NaN in gz", line=12)
    assert str(err) == "walk.csv:12: NaN in gz"
