"""Exceptions raised by the runtime. Each names the bad value and what was expected."""


class C2FTPError(Exception):
    """Base class of every error the runtime raises on purpose."""


class InputError(C2FTPError, ValueError):
    """An input array or argument does not match what the bundle expects."""


class BundleError(C2FTPError):
    """A bundle directory is missing files, corrupt, or of another format version."""
