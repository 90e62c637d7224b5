"""Errors that COLMAR reports to users as one clear line (no deep stack traces)."""


class ColmarError(Exception):
    """Base class: the message names the file, key or value at fault. The CLI prints it and exits with
    `exit_code` (2: bad input)."""

    exit_code = 2


class SceneError(ColmarError):
    """A scene spec, mesh file or scene asset is missing, unreadable or unusable."""


class SceneWarning(UserWarning):
    """A scene that loads but looks wrong (e.g. its up axis); the CLI prints it as one line."""


class ConfigError(ColmarError):
    """A config file or override has an unknown key, a wrong type or a bad value; `key` is the key
    path at fault where one is (load_config then names the file or override that set it)."""

    def __init__(self, message: str, key: str = ""):
        super().__init__(message)
        self.key = key


class ClusterLost(ColmarError):
    """The Ray cluster a command runs on went away (its head stopped or crashed): not the user's input."""

    exit_code = 3
