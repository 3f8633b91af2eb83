"""The one error type the command line turns into a message and a non-zero exit (never a
traceback): everything input can cause is raised as a ``TrainError`` whose text names the file or
field and says what to do."""


class TrainError(Exception):
    """A problem with the input or the environment, explained for the person who ran the command."""


class Stopped(Exception):
    """Training was asked to stop (Ctrl-C in the loop) before it finished."""
