"""The console's learning status: one line updated in place on a terminal, lines elsewhere."""

from __future__ import annotations

import io
import re

import pytest

from assistant.runtime.console import STATUS_UPDATE, Console


class FakeTty(io.StringIO):
    """A text stream that says it is a terminal."""

    def isatty(self) -> bool:
        return True


class Screen:
    """The few terminal controls the console writes, played onto rows of text."""

    def __init__(self) -> None:
        self.rows: list[str] = [""]
        self.row = self.col = 0
        self.saved = (0, 0)

    def feed(self, data: str) -> Screen:
        for token in re.findall(r"\x1b\[\d*[A-Za-z]|\x1b[78]|.|\n", data, re.DOTALL):
            if token == "\n":
                self.row, self.col = self.row + 1, 0
            elif token == "\r":
                self.col = 0
            elif token == "\x1b7":
                self.saved = (self.row, self.col)
            elif token == "\x1b8":
                self.row, self.col = self.saved
            elif token == "\x1b[1A":
                self.row = max(0, self.row - 1)
            elif token == "\x1b[2K":
                self.rows[self.row] = ""
            elif token.startswith("\x1b"):
                raise AssertionError(f"unexpected control {token!r}")
            else:
                while len(self.rows) <= self.row:
                    self.rows.append("")
                line = self.rows[self.row].ljust(self.col)
                self.rows[self.row] = line[:self.col] + token + line[self.col + 1:]
                self.col += 1
            while len(self.rows) <= self.row:
                self.rows.append("")
        return self

    def text(self) -> list[str]:
        return [r for r in self.rows if r]


def test_learning_on_a_terminal_is_one_line_updated_in_place() -> None:
    out = FakeTty()
    console = Console(False, out=out)
    assert console.live
    console.info("ready: type a delivery request (Ctrl-D to quit)")
    for n in (20, 40, 60):
        console.progress(f"idle learning episodes after 20 episodes ({n} in all)", episodes=n)
    assert Screen().feed(out.getvalue()).text() == [
        "  [ready: type a delivery request (Ctrl-D to quit)]",
        "  [idle learning episodes after 20 episodes (60 in all)]"]
    assert out.getvalue().count("\n") == 2  # one line for all three sessions


class Terminal(FakeTty):
    """A fake terminal: what the console writes and what the person types land on one screen."""

    def __init__(self) -> None:
        super().__init__()
        self.screen = Screen()

    def write(self, s: str) -> int:
        self.screen.feed(s)
        return super().write(s)

    def type(self, keys: str) -> None:
        """The terminal's echo of the person's keys (a line entered ends in a newline)."""
        self.screen.feed(keys)


def test_an_update_leaves_what_the_person_is_typing_alone() -> None:
    tty = Terminal()
    console = Console(False, out=tty)
    console.progress("learning (20 in all)")
    tty.type("a coke for")
    console.progress("learning (40 in all)")
    tty.type(" bob")
    assert tty.screen.text() == ["  [learning (40 in all)]", "a coke for bob"]
    assert (tty.screen.row, tty.screen.col) == (1, len("a coke for bob"))


def test_other_output_and_entered_lines_keep_the_status_as_a_transcript_line() -> None:
    tty = Terminal()
    console = Console(False, out=tty, err=io.StringIO())
    console.progress("learning (20 in all)")
    console.progress("learning (40 in all)")
    console.robot("How can I help you?")
    console.progress("learning (60 in all)")
    console.warn("no audio output")
    console.progress("learning (80 in all)")
    tty.type("a coke for bob\n")
    console.line_entered()  # the stdin reader saw the line
    console.progress("learning (100 in all)")
    console.event("voice", "", text="nothing in prose")  # prints nothing: the status stays
    console.progress("learning (120 in all)")
    assert tty.screen.text() == [
        "  [learning (40 in all)]", "robot> How can I help you?", "  [learning (60 in all)]",
        "  [learning (80 in all)]", "a coke for bob", "  [learning (120 in all)]"]


def test_a_long_status_is_cut_to_one_row() -> None:
    out = FakeTty()
    console = Console(False, out=out)
    console.progress("x" * 200)
    console.progress("y" * 200)
    rows = Screen().feed(out.getvalue()).text()
    assert len(rows) == 1 and len(rows[0]) < 80 and rows[0].endswith("...")


@pytest.mark.parametrize("json_lines", [True, False])
def test_json_and_pipes_get_progress_as_info_byte_for_byte(json_lines: bool) -> None:
    def written(stream: io.StringIO, call: str) -> str:
        console = Console(json_lines, out=stream, clock=lambda: 12.5)
        for n in (20, 40):
            getattr(console, call)(f"idle learning ({n} in all)", episodes=n, resolved=True)
        return stream.getvalue()

    lines = written(io.StringIO(), "info")
    assert written(io.StringIO(), "progress") == lines
    assert lines.count("\n") == 2 and "\x1b" not in lines
    if json_lines:  # with --json a terminal gets the same lines
        assert written(FakeTty(), "progress") == lines


def test_the_update_is_save_up_erase_write_restore() -> None:
    assert STATUS_UPDATE.format(line="L") == "\x1b7\x1b[1A\r\x1b[2KL\x1b8"
