"""The gaze source operator: where the human looks, from an eye tracker (LSL, Pupil Core) or a
recorded trace (CSV, XDF), as `Gaze` on output `raw` in image coordinates of the first-person
video. Wire it as `run: [python3, ../operators/gaze/gaze.py]` (docs/devices/gaze.md)."""

import sys

from hitl_flow import Node, checking, error, info, warn, wiring_from_env

# The modules beside this file, which Python finds first: it puts a script's directory on sys.path.
import params
from publish import Publisher
from report import SetupError
from screen import Mapping


def open_source(config: params.Config):
    """The source `source:` names, checked now: a file or package absent fails before any wait."""
    if config.scheme == "lsl":
        from lsl_source import LslSource

        return LslSource(config.target, config.lsl_config)
    if config.scheme == "file":
        from csv_source import CsvSource

        return CsvSource(config.target, config.pace)
    if config.scheme == "xdf":
        from xdf_source import XdfSource

        return XdfSource(config.target, config.pace)
    from pupil_source import PupilSource

    return PupilSource(config.target)


def check() -> int:
    """`--check` (`check: true`): the params and the files they name, with no session and no
    source opened."""
    try:
        config = params.parse(wiring_from_env().get("params") or {})
        params.check_files(config)
    except params.ParamError as failure:
        error(str(failure))
        return 1
    return 0


def main() -> int:
    if checking():
        return check()
    with Node.from_env() as node:
        try:
            config = params.parse(node.params)
            source = open_source(config)
        except (params.ParamError, SetupError) as failure:
            error(str(failure))
            return 1
        out = node.output("raw")
        # A subscriber first, so that no sample is lost; a flow without one still runs.
        if not out.wait_for_subscribers(config.wait_for_subscribers_s) and node.running:
            warn(f"no subscriber on 'raw' after {config.wait_for_subscribers_s:g} s: publishing anyway")
        publisher = Publisher(out, Mapping(config))
        for item in source.samples(lambda: node.running):
            publisher.take(item)
        info(publisher.summary())
    return 0


if __name__ == "__main__":
    sys.exit(main())
