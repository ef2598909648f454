"""Typed errors: each names the rule that failed, so a user can fix the input."""


class RobotControlError(Exception):
    """Base class of every error the package raises on purpose."""


class ConfigError(RobotControlError, ValueError):
    """A configuration file or key is malformed; the message names the key."""


class GainError(RobotControlError, ValueError):
    """A gain set violates a declared range or a stability bound; the message names the rule."""


class CommandError(RobotControlError, ValueError):
    """A command vector was rejected (NaN/inf, wrong length, wrong publisher)."""


class BagError(RobotControlError):
    """An MCAP bag cannot be read or does not hold what was asked for."""
