"""`xdf:PATH`: the first stream of type `Gaze` in an XDF recording (LabRecorder's format), read
with pyxdf: channels x, y and optionally confidence, its time stamps as `t_s`."""

import logging
import os
from typing import Callable, Iterator, Union

from replay import Row, replay
from hitl_flow import warn
from report import SetupError, missing
from sample import Item, Reject, Sample, from_channels


class XdfSource:
    def __init__(self, path: str, pace: bool):
        self.path, self.pace = path, pace
        try:
            import pyxdf
        except ImportError:
            raise missing("pyxdf==1.17.5", "xdf:") from None
        if not os.path.isfile(path):
            raise SetupError(
                f"cannot open xdf:{path}: no such file (relative paths are relative to the dataflow "
                "file's directory)"
            )
        # pyxdf's warnings (a damaged chunk skipped, clocks it could not align) as our log lines.
        logging.getLogger("pyxdf").addHandler(_Warnings())
        try:
            streams, _header = pyxdf.load_xdf(path)
        except Exception as error:  # noqa: BLE001 — pyxdf raises anything on a broken file
            raise SetupError(f"cannot read xdf:{path}: {error}") from None
        gaze = [s for s in streams if _info(s, "type") == "Gaze"]
        if not gaze:
            found = ", ".join(f"'{_info(s, 'name')}' ({_info(s, 'type')})" for s in streams) or "none"
            raise SetupError(f"xdf:{path} has no stream of type Gaze (streams: {found})")
        self.stream = gaze[0]

    def samples(self, running: Callable[[], bool]) -> Iterator[Item]:
        yield from replay(self._rows(), self.pace, running, f"xdf:{self.path} (stream '{_info(self.stream, 'name')}')")

    def _rows(self) -> Iterator[Union[Row, Reject]]:
        for values, t_s in zip(self.stream["time_series"], self.stream["time_stamps"]):
            item = from_channels(0, list(values))
            if isinstance(item, Sample):
                yield Row(float(t_s), item.x, item.y, item.valid, item.confidence)
            else:
                yield item


class _Warnings(logging.Handler):
    def emit(self, record: logging.LogRecord) -> None:
        warn(f"pyxdf: {record.getMessage()}")


def _info(stream: dict, key: str) -> str:
    # pyxdf keeps every header field as a list of strings.
    value = stream.get("info", {}).get(key) or ["?"]
    return str(value[0])
