"""`lsl:` / `lsl:NAME`: a Lab Streaming Layer stream of type `Gaze` (x, y and optionally
confidence), read with pylsl. A stream not found, or lost, is looked for again with backoff;
nothing is published meanwhile."""

import math
import os
from typing import Callable, Iterator, Optional

from hitl_flow import Backoff, info, now_ns, warn
from report import SetupError, State, missing
from sample import Item, Reject, from_channels, implausible

CONNECT_TIMEOUT_S = 2.0


class LslSource:
    def __init__(self, name: str, config_path: Optional[str]):
        if config_path is not None:
            if not os.path.isfile(config_path):
                raise SetupError(
                    f"lsl_config {config_path}: no such file (a liblsl config such as "
                    "../configs/lsl/loopback.cfg, relative to the dataflow file's directory)"
                )
            # Read by liblsl once, at its first use: it must be in the environment before.
            os.environ["LSLAPICFG"] = os.path.abspath(config_path)
        try:
            import pylsl
        except (ImportError, RuntimeError):  # RuntimeError: pylsl found no liblsl to load
            raise missing("pylsl==1.18.6", "lsl:") from None
        self.lsl = pylsl
        self.wanted = "stream of type Gaze" + (f" named '{name}'" if name else "")
        self.predicate = "type='Gaze'" + (f" and name='{name}'" if name else "")
        self.offset_ns = self._clock_offset()

    def _clock_offset(self) -> int:
        """Our clock minus LSL's (`local_clock()`, monotonic), from the tightest of a few readings."""
        best = None
        for _ in range(16):
            before = now_ns()
            lsl = self.lsl.local_clock()
            after = now_ns()
            if best is None or after - before < best[0]:
                best = (after - before, (before + after) // 2 - round(lsl * 1e9))
        info(f"clock: ours = LSL local_clock() + {best[1] / 1e9:.6f} s (measured once, ±{best[0] / 2e3:.1f} µs)")
        return best[1]

    def samples(self, running: Callable[[], bool]) -> Iterator[Item]:
        backoff, state = Backoff(), State()
        while running():
            found = self.lsl.resolve_bypred(self.predicate, 1, Backoff.FIRST_S)
            if not found:
                state.enter("missing", warn, f"lsl: no {self.wanted} found; retrying (backoff 0.25 → 5 s)")
                backoff.wait(running)
                continue
            stream = found[0]
            inlet = self.lsl.StreamInlet(stream, recover=False)  # a loss raises, and is ours to retry
            try:
                # The clock first (LSL probes it for about half a second): the stream opened
                # before would pile up samples meanwhile, published late in one burst.
                inlet.time_correction(timeout=CONNECT_TIMEOUT_S)
                inlet.open_stream(timeout=CONNECT_TIMEOUT_S)
                backoff.reset()
                state.enter("connected", info, f"lsl: receiving {self._describe(stream)}")
                yield from self._pull(inlet, running)
            except (self.lsl.util.LostError, self.lsl.util.TimeoutError) as error:
                how = "lost" if isinstance(error, self.lsl.util.LostError) else "not answering"
                state.enter("missing", warn, f"lsl: stream '{stream.name()}' {how}; retrying (backoff 0.25 → 5 s)")
                backoff.wait(running)
            finally:
                inlet.close_stream()

    def _pull(self, inlet, running: Callable[[], bool]) -> Iterator[Item]:
        while running():
            chunk, stamps = inlet.pull_chunk(timeout=0.1, max_samples=512, min_samples=1)  # at once, not per 0.1 s
            if not stamps:
                continue
            # LSL's estimate of the outlet's clock against ours, kept current in its background.
            correction = inlet.time_correction(timeout=CONNECT_TIMEOUT_S)
            now = now_ns()
            for values, stamp in zip(chunk, stamps):
                lsl_ns = (stamp + correction) * 1e9
                if not math.isfinite(lsl_ns):
                    yield Reject(f"time stamp {stamp}")
                    continue
                stamp_ns = round(lsl_ns) + self.offset_ns
                yield implausible(stamp_ns, now) or from_channels(stamp_ns, values)

    def _describe(self, stream) -> str:
        formats = self.lsl.lib.fmt2string
        kind = stream.channel_format()
        return (
            f"'{stream.name()}' from {stream.hostname()} ({stream.channel_count()} channels "
            f"{formats[kind] if 0 <= kind < len(formats) else kind}, {stream.nominal_srate():g} Hz nominal)"
        )
