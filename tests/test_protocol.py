"""The protocol codec: every command encoded and parsed both ways, every range checked both ways.

The expected bytes are written out by hand from the fact sheet (KHEPERA.md section 1.3), not
computed with the codec, so a codec that drifts from the fact sheet fails here.
"""

from __future__ import annotations

import pytest

from bard_lab import khepera
from bard_lab.protocol import (
    KHEPERA,
    CommandError,
    Field,
    Profile,
    RejectedCommand,
    ReplyError,
    UnknownCommand,
    WrongReply,
    encode_command,
    encode_reply,
    parse_command,
    parse_reply,
)

# (letter, args, command bytes, reply values, reply bytes) for every command of the fact sheet
CASES = [
    ("A", (3800, 800, 100), b"A,3800,800,100\n", (), b"a\r\n"),
    ("B", (), b"B\n", ("5.02", "5.01"), b"b,5.02,5.01\r\n"),
    ("C", (1000, -1000), b"C,1000,-1000\n", (), b"c\r\n"),
    ("D", (20, -20), b"D,20,-20\n", (), b"d\r\n"),
    ("E", (), b"E\n", (12, -3), b"e,12,-3\r\n"),
    ("F", (3000, 20, 4000), b"F,3000,20,4000\n", (), b"f\r\n"),
    ("G", (0, 0), b"G,0,0\n", (), b"g\r\n"),
    ("H", (), b"H\n", (-2147483648, 2147483647), b"h,-2147483648,2147483647\r\n"),
    ("I", (5,), b"I,5\n", (1023,), b"i,1023\r\n"),
    ("J", (20, 64, 20, 64), b"J,20,64,20,64\n", (), b"j\r\n"),
    ("K", (), b"K\n", (1, 0, 0, 0, 1, -5), b"k,1,0,0,0,1,-5\r\n"),
    ("L", (1, 2), b"L,1,2\n", (), b"l\r\n"),
    ("N", (), b"N\n", (0, 10, 20, 30, 400, 500, 1000, 1023),
     b"n,0,10,20,30,400,500,1000,1023\r\n"),
    ("O", (), b"O\n", (500, 499, 480, 470, 50, 20, 500, 511),
     b"o,500,499,480,470,50,20,500,511\r\n"),
    ("P", (-255, 255), b"P,-255,255\n", (), b"p\r\n"),
    ("R", (63,), b"R,63\n", (255,), b"r,255\r\n"),
    ("T", (1, "D,1"), b"T,1,D,1\n", (1, "d"), b"t,1,d\r\n"),
    ("W", (7, 32), b"W,7,32\n", (), b"w\r\n"),
]


def test_every_fact_sheet_command_is_in_the_table():
    assert sorted(KHEPERA.commands) == list("ABCDEFGHIJKLNOPRTW")
    assert {c[0] for c in CASES} == set(KHEPERA.commands)


@pytest.mark.parametrize("letter,args,cmd,values,reply", CASES, ids=[c[0] for c in CASES])
def test_round_trip_both_ways(letter, args, cmd, values, reply):
    # host side
    assert encode_command(letter, *args) == cmd
    assert parse_reply(letter, reply) == values
    # robot side
    assert parse_command(cmd[:-1]) == (letter, args)
    assert encode_reply(letter, values) == reply


def test_turret_reply_text_keeps_its_commas():
    assert parse_reply("T", b"t,1,h,0,200\r\n") == (1, "h,0,200")
    assert parse_command(b"T,1,H,0") == ("T", (1, "H,0"))


# ---- range checks, host -> robot ------------------------------------------------------------
@pytest.mark.parametrize("letter,args", [
    ("D", (128, 0)), ("D", (0, -128)), ("P", (256, 0)), ("C", (2**23 - 1, 0)),
    ("G", (2**31, 0)), ("I", (khepera.ADC_CHANNELS,)), ("I", (-1,)), ("L", (2, 1)),
    ("L", (0, 3)), ("R", (64,)), ("W", (256, 0)), ("W", (0, 64)), ("J", (128, 64, 20, 64)),
    ("J", (20, 256, 20, 64)), ("A", (-1, 0, 0)), ("T", (32, "B")),
])
def test_encode_refuses_out_of_range(letter, args):
    with pytest.raises(CommandError) as err:
        encode_command(letter, *args)
    assert isinstance(err.value, ValueError)
    assert letter in str(err.value) and ".." in str(err.value)


def test_encode_limits_are_inclusive():
    m = khepera.MAX_SPEED_UNITS
    assert encode_command("D", m, -m) == f"D,{m},{-m}\n".encode()
    assert encode_command("G", khepera.COUNTER_MIN, khepera.COUNTER_MAX).startswith(b"G,-2147")


@pytest.mark.parametrize("args", [(1.5, 0), (True, 0), ("5", 0), (None, 0)])
def test_encode_refuses_non_integers(args):
    with pytest.raises(TypeError, match="integer"):
        encode_command("D", *args)


@pytest.mark.parametrize("letter,args", [("D", (1,)), ("H", (1,)), ("B", (0, 0)), ("T", (1,))])
def test_encode_refuses_wrong_argument_count(letter, args):
    with pytest.raises(CommandError, match="argument"):
        encode_command(letter, *args)


@pytest.mark.parametrize("text", ["", "D\n1", "é", "B\r"])
def test_encode_refuses_bad_turret_text(text):
    with pytest.raises(CommandError, match="turret command"):
        encode_command("T", 1, text)


def test_unknown_letters():
    for letter in "MQSUVXYZ":
        with pytest.raises(UnknownCommand, match=letter):
            encode_command(letter)
    with pytest.raises(TypeError):
        encode_command(3)  # type: ignore[arg-type]


# ---- range checks, robot -> host ------------------------------------------------------------
@pytest.mark.parametrize("letter,line", [
    ("N", b"n,0,0,0,0,0,0,0,1024\r\n"),
    ("N", b"n,0,0,0,0,0,0,0,-1\r\n"),
    ("O", b"o,0,0,0,0,0,0,0,9999\r\n"),
    ("I", b"i,1024\r\n"),
    ("R", b"r,256\r\n"),
    ("E", b"e,40000,0\r\n"),
    ("H", b"h,2147483648,0\r\n"),
    ("K", b"k,2,0,0,0,0,0\r\n"),
])
def test_parse_refuses_out_of_range(letter, line):
    with pytest.raises(ReplyError, match="outside"):
        parse_reply(letter, line, sent=f"{letter}\n".encode())


@pytest.mark.parametrize("line,why", [
    (b"n,0,0,0,0,0,0,0,0", "does not end"),          # truncated: no CR LF
    (b"n,0,0,0,0,0,0,0,0\n", "does not end"),        # LF only
    (b"n,0,0,0,0,0,0,0\r\n", "7 value"),             # a value lost
    (b"n,0,0,0,0,0,0,0,0,0\r\n", "9 value"),         # a value too many
    (b"n,0,0,0,x,0,0,0,0\r\n", "not an integer"),
    (b"n,0,0,0,,0,0,0,0\r\n", "not an integer"),
    (b"n,0,0,0,1 0,0,0,0,0\r\n", "not an integer"),
    (b"n,0,0,0,0\xb0,0,0,0,0\r\n", "non-ASCII"),
    (b"n,0,0,0,0\x00,0,0,0,0\r\n", "control"),
    (b"q,0,0,0,0,0,0,0,0\r\n", "start with 'n'"),
    (b"N,0,0,0,0,0,0,0,0\r\n", "start with 'n'"),    # an echo of an upper-case command
    (b"\r\n", "start with 'n'"),
    (b"n" + b",1" * 100 + b"\r\n", "bytes long"),
])
def test_parse_refuses_garbled_lines(line, why):
    with pytest.raises(ReplyError, match=why) as err:
        parse_reply("N", line, sent=b"N\n")
    assert err.value.sent == b"N\n" and err.value.received == line
    assert "sent b'N\\n'" in str(err.value)


def test_reply_to_another_command_is_a_wrong_reply():
    with pytest.raises(WrongReply, match="answers command H, not N"):
        parse_reply("N", b"h,1,2\r\n")


@pytest.mark.parametrize("line", [b"z,Protocol error\r\n", b"z,Turret order not supported\r\n",
                                  b"Command not found\r\n"])
def test_error_replies_are_rejections(line):
    with pytest.raises(RejectedCommand, match="error reply"):
        parse_reply("D", line)
    assert KHEPERA.is_error_reply(line)


def test_version_reply_must_be_decimals():
    assert parse_reply("B", b"b,0.00,5.01\r\n") == khepera.VIRTUAL_VERSION
    assert parse_reply("B", b"b,0,0\r\n") == ("0", "0")  # Webots' simulated robot
    for line in (b"b,5.02\r\n", b"b,5.x2,5.01\r\n", b"b,-5.02,5.01\r\n", b"b,,\r\n"):
        with pytest.raises(ReplyError):
            parse_reply("B", line)


def test_acknowledgement_with_values_is_refused():
    with pytest.raises(ReplyError, match="1 value"):
        parse_reply("D", b"d,5\r\n")


# ---- robot side: malformed commands -------------------------------------------------------
@pytest.mark.parametrize("line,cls", [
    (b"", CommandError), (b"D", CommandError), (b"D,1", CommandError), (b"D,1,2,3", CommandError),
    (b"D,a,2", CommandError), (b"D,1,128", CommandError), (b"D,1,", CommandError),
    (b"d,1,1", UnknownCommand), (b"X", UnknownCommand), (b"\xff\xfe", CommandError),
    (b"N\x00", CommandError), (b"H,", CommandError), (b"T,1", CommandError),
    (b"T,99,B", CommandError), (b"D" + b"1" * 200, CommandError), (b" D,1,1", UnknownCommand),
])
def test_parse_command_refuses_malformed(line, cls):
    with pytest.raises(cls):
        parse_command(line)


def test_encode_reply_checks_ranges():
    with pytest.raises(CommandError, match="outside"):
        encode_reply("N", (0,) * 7 + (1024,))
    with pytest.raises(CommandError, match="8 value"):
        encode_reply("N", (0,) * 7)
    with pytest.raises(CommandError, match="5.02"):
        encode_reply("B", ("five", "5.01"))
    with pytest.raises(CommandError):
        encode_reply("T", (1,))


def test_error_reply_lines():
    assert KHEPERA.error_reply() == b"z,Protocol error\r\n"
    assert KHEPERA.error_reply("unknown") == b"z,Command not found\r\n"
    assert KHEPERA.error_reply("turret") == b"z,Turret order not supported\r\n"
    assert not KHEPERA.is_error_reply(b"n,0,0,0,0,0,0,0,0\r\n")


def test_retry_safety():
    assert KHEPERA.safe_to_retry("D", (5, 5))
    assert KHEPERA.safe_to_retry("L", (0, 1))
    assert not KHEPERA.safe_to_retry("L", (0, 2))
    assert not KHEPERA.safe_to_retry("T", (1, "D,1"))


def test_a_second_profile_is_just_another_table():
    """The codec holds no Khepera specifics: a made-up two-command robot with CR terminators."""
    from bard_lab.protocol import Command

    toy = Profile(
        name="toy",
        commands={"S": Command("S", "set", (Field("v", 0, 9),)),
                  "Q": Command("Q", "query", (), (Field("x", -1, 1),))},
        terminator=b"\r", reply_end=b"\n", error_letter="!", error_texts={"protocol": "bad"},
    )
    assert toy.encode_command("S", 9) == b"S,9\r"
    assert toy.parse_reply("Q", b"q,-1\n") == (-1,)
    assert toy.error_reply() == b"!,bad\n"
    with pytest.raises(UnknownCommand):
        toy.encode_command("D", 1, 1)
    with pytest.raises(CommandError):
        toy.encode_command("S", 10)


def test_the_docs_table_has_a_row_for_every_command():
    from pathlib import Path

    doc = (Path(__file__).parent.parent / "docs" / "protocol.md").read_text(encoding="utf-8")
    for letter in KHEPERA.commands:
        assert f"| `{letter}` |" in doc, letter
    assert doc.count("UNCONFIRMED") >= 1 and "## Choices" in doc
