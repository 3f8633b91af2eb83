"""Native libraries that print on stderr what says nothing to a person reading a flow's log
(pybullet's build time as it loads, the EGL plugin's device choice): stderr, at the file
descriptor, goes nowhere while they load."""

import contextlib
import os


@contextlib.contextmanager
def stderr_away():
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 2)
    os.close(devnull)
    try:
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
