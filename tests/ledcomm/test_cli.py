"""Tests of ledcomm/cli.py: encode/decode commands, JSON, exit codes, one-line errors."""

import json
import subprocess
import sys

import pytest

from ledcomm.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


class TestEncodeDecode:
    def test_encode_json_then_decode(self, capsys):
        code, out, _ = run(capsys, "encode", "--signal", "call_for_help", "--state", "a=0.5,n=1,c=1", "--json")
        assert code == 0
        data = json.loads(out)
        assert len(data["symbols"]) == 8 and len(data["colours"]) == 8
        code, out, _ = run(capsys, "decode", data["letters"], "--json")
        assert code == 0
        assert json.loads(out)["message"] == data["message"]
        assert json.loads(out)["message"]["state"]["n"] == 1.0

    def test_argument_signal(self, capsys):
        code, out, _ = run(capsys, "encode", "--signal", "rat_spotted_your_area", "--arg", "5")
        assert code == 0
        letters = out.splitlines()[0]
        code, out, _ = run(capsys, "decode", letters)
        assert out.strip() == "rat_spotted_your_area(arg=5)"


class TestErrors:
    @pytest.mark.parametrize("argv, match", [
        (["encode", "--signal", "nope"], "unknown signal 'nope'"),
        (["encode", "--signal", "patrolling", "--state", "q=1"], "unknown state parameter"),
        (["encode", "--signal", "patrolling", "--state", "a=2"], r"must be in \[0, 1\]"),
        (["encode", "--signal", "inactive"], "needs --arg in 0..3"),
        (["encode", "--signal", "patrolling", "--state", "a=1,a=0"], "state parameter a given twice"),
        (["encode", "--signal", "patrolling", "--state", "=1"], "state item '=1' must look like name=value"),
        (["decode", "r,g,b"], "has 8 rows, got 3"),
        (["decode", "r" * 300], "has 8 rows, got 300"),  # too long a name for a file: letters, not a path
        (["decode", "r,r,r,r,r,r,r,r"], "check symbol failed"),
        (["decode", "-,g,g,r,r,r,y,y"], "row 0 is off / not visible"),  # a frame, not an unknown option
        (["decode", "--json", "-,-,-,-,-,-,-,-"], "row 0 is off / not visible"),
        (["decode", ""], "give row letters"),
        (["decode", "/"], "/ is a folder; give row letters or the path of an image"),
        (["decode", "r,g,b,y,c,m,r,g", "--pitch", "5"], "--pitch is for images"),
    ])
    def test_user_errors_exit_2_one_line(self, capsys, argv, match):
        code, _, err = run(capsys, *argv)
        assert code == 2
        assert len(err.strip().splitlines()) == 1
        assert "Traceback" not in err
        import re

        assert re.search(match, err)

    @pytest.mark.parametrize("argv", [["decode", "{long}.png"], ["evaluate", "{long}"],
                                      ["run", "--mode", "oracle", "--out", "{long}"]])
    def test_a_path_no_file_can_have_is_a_user_error(self, capsys, tmp_path, argv):
        long = str(tmp_path / ("a" * 300))  # over the 255 bytes a file name may have
        code, _, err = run(capsys, *(a.format(long=long) for a in argv))
        assert code == 2
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
        assert "File name too long" in err and long in err

    def test_bad_arguments_exit_2_without_traceback(self):
        proc = subprocess.run([sys.executable, "-m", "ledcomm.cli", "encode", "--frobnicate"],
                              capture_output=True, text=True)
        assert proc.returncode == 2
        assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1

    def test_a_reader_that_goes_away_ends_it_quietly(self):
        """`ledcomm encode ... | head -c 1`: no traceback, the exit status a SIGPIPE gives."""
        proc = subprocess.Popen([sys.executable, "-m", "ledcomm.cli", "encode", "--signal", "patrolling"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        proc.stdout.close()  # before the command writes: its first line meets a closed pipe
        err = proc.stderr.read().decode()
        assert proc.wait() == 141 and err == ""

    def test_an_unknown_option_is_named_by_its_command(self, capsys):
        with pytest.raises(SystemExit) as exit_:
            main(["encode", "--signal", "patrolling", "--frobnicate"])
        assert exit_.value.code == 2
        assert capsys.readouterr().err == "ledcomm encode: error: unrecognized arguments: --frobnicate (see --help)\n"

    def test_help_lists_commands(self):
        proc = subprocess.run([sys.executable, "-m", "ledcomm.cli", "--help"], capture_output=True, text=True)
        assert proc.returncode == 0 and "encode" in proc.stdout and "decode" in proc.stdout

    def test_the_workflows_of_the_help_are_commands_it_takes(self, capsys):
        """Every example `ledcomm --help` shows parses, and the encode example shows the frame the decode one reads."""
        from ledcomm.cli import WORKFLOWS, build_parser

        lines = [line.split("  ")[1].split() for line in WORKFLOWS.splitlines() if line.startswith("  ledcomm ")]
        assert {argv[1] for argv in lines} >= {"run", "render", "train-decoder", "evaluate", "bench", "encode"}
        parser = build_parser()
        for argv in lines:
            parser.parse_args(argv[1:])  # exits 2 on an option the command does not have
        encode = next(argv for argv in lines if argv[1] == "encode")
        decode = next(argv for argv in lines if argv[1] == "decode")
        assert run(capsys, *encode[1:])[1].splitlines()[0] == decode[2]

    def test_encode_help_lists_signals(self):
        proc = subprocess.run([sys.executable, "-m", "ledcomm.cli", "encode", "--help"], capture_output=True,
                              text=True)
        assert "zone_exchange_accept" in proc.stdout and "call_for_help" in proc.stdout

    def test_encode_does_not_import_torch_or_pybullet(self):
        code = ("import sys; from ledcomm.cli import main; main(['encode','--signal','patrolling']);"
                "assert 'torch' not in sys.modules and 'pybullet' not in sys.modules, sorted(sys.modules)")
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr


def test_packed_letters_whose_first_row_is_off_are_a_frame_not_an_option(capsys):
    code, _, err = run(capsys, "decode", "-ygrrryy")
    assert code == 2 and "row 0 is off" in err
