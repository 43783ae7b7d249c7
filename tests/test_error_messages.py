"""Error messages print numbers, not numpy reprs (issue 12: ``timestamp t=np.float64(2.983919) goes
backwards``). The readers hold timestamps in numpy arrays; a message must show them as the file
wrote them."""

from __future__ import annotations

import pytest

from app.cli import main
from app.io import load_recording
from drivers.errors import InputFormatError

HEADER = "t,gx,gy,gz,ax,ay,az\n"


def _walk_csv(path, times):
    with open(path, "w") as f:
        f.write(HEADER)
        for t in times:
            f.write(f"{t!r},0.01,0.0,0.0,0.0,0.0,9.81\n")
    return path


def _times(n=300):
    return [round(k / 100.0, 2) for k in range(n)]


def test_backwards_timestamp_message_names_the_numbers(tmp_path, capsys):
    t = _times()
    t[300 - 1] = 2.983919  # after 2.98 ... 2.99 came 2.983919: the case, row 300 of the data
    t[299 - 1] = 2.99
    path = _walk_csv(tmp_path / "walk.csv", t)
    code = main(["replay", str(path), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err == (f"gyrocal replay: {path}:301: timestamp t=2.983919 goes backwards (previous 2.99); "
                   "timestamps must strictly increase")


@pytest.mark.parametrize("t_bad, kind", [(1.5, "repeated"), (1.25, "goes backwards")])
def test_timestamp_errors_carry_no_numpy_repr(tmp_path, t_bad, kind):
    t = _times()
    t[151] = t_bad  # after 1.5
    path = _walk_csv(tmp_path / "w.csv", t)
    with pytest.raises(InputFormatError) as exc:
        load_recording(path)
    msg = str(exc.value)
    assert f"timestamp t={t_bad!r} {kind} (previous 1.5)" in msg
    assert "np." not in msg and "float64" not in msg


@pytest.mark.parametrize("name, text, expected", [
    ("ref.csv", "t,bias_x,bias_y,bias_z\n0,0,0,0\n2.5,0,0,0\n2.25,0,0,0\n",
     "t must be strictly increasing (2.25 after 2.5)"),
    ("ref.json", '{"t_s": [0, 2.5, 2.25], "bias_deg_s": [[0, 0, 0], [0, 0, 0], [0, 0, 0]]}',
     "t_s must be strictly increasing: t_s[2] = 2.25 after 2.5"),
])
def test_reference_file_time_errors_print_numbers(tmp_path, name, text, expected):
    from app.io.reference_file import read_reference_file

    p = tmp_path / name
    p.write_text(text)
    with pytest.raises(InputFormatError) as exc:
        read_reference_file(p)
    assert expected in str(exc.value) and "np." not in str(exc.value)
