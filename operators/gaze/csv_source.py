"""`file:PATH`: a CSV trace with the header `t_s,x,y,valid` or `t_s,x,y,valid,confidence`."""

import csv
import math
from typing import Callable, Iterator, Union

from replay import Row, replay
from report import SetupError
from sample import Item, Reject, number

HEADERS = (["t_s", "x", "y", "valid"], ["t_s", "x", "y", "valid", "confidence"])
TRUE, FALSE = ("1", "true"), ("0", "false")


class CsvSource:
    def __init__(self, path: str, pace: bool):
        self.path, self.pace = path, pace
        try:
            # errors="replace": a byte that is not UTF-8 spoils its row only, not the run.
            self.file = open(path, newline="", encoding="utf-8", errors="replace")
        except OSError as error:
            raise SetupError(
                f"cannot open file:{path}: {error.strerror} (relative paths are relative to the "
                "dataflow file's directory)"
            ) from None
        self.rows = csv.reader(self.file)
        try:
            header = [h.strip() for h in next(self.rows, [])]
        except csv.Error as error:
            raise SetupError(f"file:{path}: the first line is not CSV ({error})") from None
        if header not in HEADERS:
            first = ",".join(header)[:80]  # cut: the line may be a whole binary file
            raise SetupError(f"file:{path}: the first line must be t_s,x,y,valid[,confidence], not {first!r}")
        self.columns = len(header)

    def samples(self, running: Callable[[], bool]) -> Iterator[Item]:
        with self.file:
            yield from replay(self._rows(), self.pace, running, f"file:{self.path}")

    def _rows(self) -> Iterator[Union[Row, Reject]]:
        while True:
            try:
                fields = next(self.rows)
            except StopIteration:
                return
            except csv.Error as error:  # a field over csv's size limit, a stray quote
                yield Reject(f"line {self.rows.line_num}: {error}")
                continue
            if not fields:
                continue  # a blank line
            if len(fields) != self.columns:
                yield Reject(f"line {self.rows.line_num}: {len(fields)} columns, the header has {self.columns}")
                continue
            valid = fields[3].strip().lower()
            t_s = number(fields[0])
            if valid not in TRUE + FALSE or math.isnan(t_s):
                yield Reject(f"line {self.rows.line_num}: t_s must be a number and valid 0, 1, true or false")
                continue
            confidence = number(fields[4]) if self.columns == 5 else None
            yield Row(t_s, number(fields[1]), number(fields[2]), valid in TRUE, confidence)
