"""The operator's params, checked once at start: every mistake is one ParamError naming its param.

Paths (`file:`, `xdf:`, `lsl_config`) stay as written: they are relative to the working
directory, which `hitl-flow up` sets to the dataflow file's directory."""

import math
import os
from dataclasses import dataclass
from typing import Optional

SCHEMES = ("lsl", "file", "xdf", "pupil")
KNOWN = ("source", "lsl_config", "units", "screen", "window", "pace", "wait_for_subscribers_s")
# The thesis's display: 23.8", 1920 × 1080.
DEFAULT_SCREEN = {"width_px": 1920, "height_px": 1080}


class ParamError(ValueError):
    pass


@dataclass(frozen=True)
class Window:
    """Where the first-person video is shown, in screen pixels."""

    x: float
    y: float
    width: float
    height: float


@dataclass(frozen=True)
class Config:
    scheme: str  # one of SCHEMES
    target: str  # lsl: the stream name ("" = any); file/xdf: the path; pupil: HOST:PORT
    lsl_config: Optional[str]
    units: str  # "normalized" or "pixels"
    screen_w: int
    screen_h: int
    window: Window
    pace: bool
    wait_for_subscribers_s: float


def parse(params: dict) -> Config:
    unknown = sorted(set(params) - set(KNOWN))
    if unknown:
        raise ParamError(f"param '{unknown[0]}': unknown (known: {', '.join(KNOWN)})")
    scheme, target = _source(params.get("source"))
    units = params.get("units", "normalized")
    if units not in ("normalized", "pixels"):
        raise ParamError(f"param 'units': 'normalized' or 'pixels', not {units!r}")
    if scheme == "pupil" and units != "normalized":
        raise ParamError("param 'units': Pupil's norm_pos is normalized; a pupil: source takes no 'pixels'")
    screen = _mapping(params, "screen", ("width_px", "height_px"), DEFAULT_SCREEN)
    w = _whole(screen["width_px"], "screen.width_px")
    h = _whole(screen["height_px"], "screen.height_px")
    window = _window(params, w, h)
    lsl_config = params.get("lsl_config")
    if lsl_config is not None and (not isinstance(lsl_config, str) or not lsl_config):
        raise ParamError(f"param 'lsl_config': the path of a liblsl config file, not {lsl_config!r}")
    pace = params.get("pace", True)
    if not isinstance(pace, bool):
        raise ParamError(f"param 'pace': true or false, not {pace!r}")
    wait = params.get("wait_for_subscribers_s", 10.0)
    if not _is_number(wait) or not 0 <= wait < 86400:
        raise ParamError(f"param 'wait_for_subscribers_s': seconds in [0, 86400), not {wait!r}")
    return Config(scheme, target, lsl_config, units, w, h, window, pace, float(wait))


def check_files(config: Config) -> None:
    """The files the params name are there (`--check`; the sources open them at start)."""
    paths = [("lsl_config", config.lsl_config)] if config.scheme == "lsl" else []
    if config.scheme in ("file", "xdf"):
        paths.append(("source", config.target))
    for param, path in paths:
        if path and not os.path.isfile(path):
            raise ParamError(
                f"param '{param}': {path}: no such file (relative paths are relative to the "
                "dataflow file's directory)"
            )


def _source(source: object) -> tuple:
    forms = "lsl:, lsl:NAME, file:PATH.csv, xdf:PATH or pupil:HOST:PORT"
    if not isinstance(source, str) or ":" not in source:
        raise ParamError(f"param 'source': one of {forms}, not {source!r}")
    scheme, target = source.split(":", 1)
    if scheme not in SCHEMES:
        raise ParamError(f"param 'source': unknown scheme '{scheme}:' (one of {forms})")
    if scheme in ("file", "xdf") and not target:
        raise ParamError(f"param 'source': {scheme}: needs a path ({scheme}:PATH)")
    if scheme == "lsl" and "'" in target:
        raise ParamError(f"param 'source': an LSL stream name without quotes, not {target!r}")
    if scheme == "pupil":
        host, _, port = target.rpartition(":")
        if not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise ParamError(f"param 'source': pupil:HOST:PORT with a port in 1..65535, not {source!r}")
    return scheme, target


def _mapping(params: dict, name: str, keys: tuple, default: dict) -> dict:
    value = params.get(name, default)
    if not isinstance(value, dict):
        raise ParamError(f"param '{name}': a mapping of {', '.join(keys)}, not {value!r}")
    for key in value:
        if key not in keys:
            raise ParamError(f"param '{name}.{key}': unknown (known: {', '.join(keys)})")
    for key in keys:
        if key not in value:
            raise ParamError(f"param '{name}.{key}': missing")
    return value


def _window(params: dict, screen_w: int, screen_h: int) -> Window:
    if "window" not in params:
        return Window(0.0, 0.0, float(screen_w), float(screen_h))
    value = _mapping(params, "window", ("x", "y", "width", "height"), {})
    for key in value:
        if not _is_number(value[key]):
            raise ParamError(f"param 'window.{key}': a number of screen pixels, not {value[key]!r}")
    x, y, width, height = (float(value[k]) for k in ("x", "y", "width", "height"))
    if width <= 0 or height <= 0:
        raise ParamError(f"param 'window': width and height must be positive, not {width:g} × {height:g}")
    if x < 0 or y < 0 or x + width > screen_w or y + height > screen_h:
        raise ParamError(
            f"param 'window': {width:g} × {height:g} at ({x:g}, {y:g}) does not fit the "
            f"{screen_w} × {screen_h} screen"
        )
    return Window(x, y, width, height)


def _whole(value: object, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 < value <= 100_000:
        raise ParamError(f"param '{name}': a whole number of pixels in 1..100000, not {value!r}")
    return value


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
