"""Typed errors raised by arm drivers."""

from __future__ import annotations


class DriverError(Exception):
    """Base class of every error an arm driver raises."""


class NotConnectedError(DriverError):
    """A method that needs a connection was called before ``connect()``."""


class NotEnabledError(DriverError):
    """A motion command was sent while motion is disabled."""


class ConnectionLostError(DriverError):
    """The arm stopped answering (port gone, heartbeat lost, stale encoders)."""


class DriveFaultError(DriverError):
    """A drive reported a fault (CiA 402 fault state, EMCY, hardware fault)."""


class UnsafeCommandError(DriverError):
    """A command was refused by the safety guard (NaN/inf, wrong shape)."""


class BackendUnavailableError(DriverError):
    """The backend's software (YARP bindings, CAN interface) is not installed."""


class ConnectionFailedError(ConnectionLostError):
    """``connect()`` could not reach the arm (no name server, no port, no node).

    A subclass of :class:`ConnectionLostError`, so code that handles a lost
    link handles a link that never came up the same way.
    """
