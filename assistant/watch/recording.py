"""Reading a recording back: the bus samples of an MCAP file (the only module that imports mcap).

A recording (`monitor --record`) holds every bus sample as sent on a JSON channel named by its
key and marked raw (`assistant.watch.foxglove_view.RAW`), beside the typed view channels; this
module reads the raw ones. It reads sequentially, record by record, so it needs no summary
section: a recorder killed outright leaves a file without one, and everything up to its last
complete chunk is recovered (`Recording.complete` is False then, and `Recording.describe` says
how much was read). A file that is not MCAP at all, or holds no bus samples, is bad input.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mcap.exceptions import InvalidMagic
from mcap.records import Channel, Footer, Message
from mcap.stream_reader import StreamReader

from assistant.watch.scene import RAW
from bus.errors import BadInputError
from bus.keyexpr import check_expr, matches


@dataclass(frozen=True, slots=True)
class Sample:
    """One bus sample as it was recorded."""

    log_time: int
    """When the recorder received it, nanoseconds since the epoch."""
    key: str
    """The bus key it was sent on."""
    payload: bytes
    """The payload exactly as sent."""


@dataclass(frozen=True, slots=True)
class Recording:
    """The bus samples of one MCAP file, in time order."""

    path: Path
    samples: tuple[Sample, ...]
    """Every raw sample read, sorted by log time (stable: arrival order on ties)."""
    complete: bool
    """True when the file ended with its footer (the recorder closed it)."""
    bytes_read: int
    """Bytes of the file up to the last record that was read whole."""
    size: int
    """The file's size in bytes."""

    def counts(self) -> dict[str, int]:
        """Samples per key."""
        out: dict[str, int] = {}
        for s in self.samples:
            out[s.key] = out.get(s.key, 0) + 1
        return out

    @property
    def duration(self) -> float:
        """Seconds from the first sample to the last (0 for fewer than two)."""
        if len(self.samples) < 2:
            return 0.0
        return (self.samples[-1].log_time - self.samples[0].log_time) / 1e9

    def describe(self) -> str:
        """One line: how many samples over how long, and for a cut file how much was read."""
        what = (f"{len(self.samples)} samples on {len(self.counts())} keys over "
                f"{self.duration:.1f} s")
        if self.complete:
            return f"{self.path}: {what}"
        return (f"{self.path} is truncated (its recorder did not close it): {what} recovered, "
                f"up to its last complete chunk ({self.bytes_read} of {self.size} bytes)")


def read_recording(path: Path | str, key_expr: str | None = None) -> Recording:
    """The bus samples of an MCAP recording (those matching ``key_expr`` when given).

    Raises:
        BadInputError: The file is missing, not MCAP, or holds no bus samples at all.
    """
    p = Path(path)
    if key_expr is not None:
        check_expr(key_expr)
    try:
        f = p.open("rb")
    except FileNotFoundError:
        raise BadInputError(f"{p}: no such file") from None
    except OSError as exc:
        raise BadInputError(f"{p}: cannot read ({exc.strerror})") from None
    raw: dict[int, str | None] = {}
    samples: list[Sample] = []
    complete = False
    bytes_read = 0
    any_channel = False
    with f:
        size = p.stat().st_size
        records = StreamReader(f, record_size_limit=1 << 30).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except InvalidMagic:
                raise BadInputError(f"{p}: not an MCAP file") from None
            except Exception:  # any failure past this point is the cut end of the file
                break
            bytes_read = f.tell()
            if isinstance(record, Channel):
                any_channel = True
                if RAW in record.metadata:  # None: a bus channel --key leaves out
                    raw[record.id] = (record.topic if key_expr is None
                                      or matches(key_expr, record.topic) else None)
            elif isinstance(record, Message):
                key = raw.get(record.channel_id)
                if key is not None:
                    samples.append(Sample(record.log_time, key, bytes(record.data)))
            elif isinstance(record, Footer):
                complete = True
    if not raw:
        what = "no channels at all" if not any_channel else "no bus channels"
        if not complete and not any_channel:
            raise BadInputError(f"{p}: truncated before any channel was written; nothing to "
                                "recover")
        raise BadInputError(f"{p}: {what} (not a krr-assistant recording)")
    samples.sort(key=lambda s: s.log_time)
    return Recording(p, tuple(samples), complete, bytes_read if not complete else size, size)
