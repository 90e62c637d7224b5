"""Errors that COLMAR reports to users as one clear line (no deep stack traces)."""


class ColmarError(Exception):
    """Base class: the message names the file, key or value at fault."""


class SceneError(ColmarError):
    """A scene spec, mesh file or scene asset is missing, unreadable or unusable."""


class ConfigError(ColmarError):
    """A config file or override has an unknown key, a wrong type or a bad value."""
