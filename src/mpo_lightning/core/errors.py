"""Errors that end a run with one line naming what to fix (no stack trace)."""


class MPOError(Exception):
    """Base of the errors a user can fix: the message says what and where."""


class ConfigError(MPOError, ValueError):
    """A config key holds a value that cannot work (names the key)."""


class DatasetError(MPOError, ValueError):
    """A dataset root is laid out wrongly (names the folder)."""


class ScanError(MPOError, ValueError):
    """A scan or panorama file cannot be read (names the file)."""


class CheckpointError(MPOError, ValueError):
    """A checkpoint is damaged, not ours, or wants to run code to load (names the file)."""
