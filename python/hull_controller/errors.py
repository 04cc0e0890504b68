"""The exceptions of :mod:`hull_controller`.

Every failure is a :class:`HullError`; its subclass says what failed::

    HullError
    ├── BusError                 the I2C device cannot be opened, or a transfer failed
    ├── ProtocolError            the controller could not answer as asked
    │   ├── PecError             a response's PEC did not match
    │   ├── NotReadyError        no response with the query's code (try again)
    │   ├── UnsupportedError     the controller lacks the extension (nothing sent)
    │   ├── RejectedError        answered, but not as asked (cannon not ready, E-stop latched)
    │   └── UnexpectedResponseError
    └── InvalidArgument          an argument out of range (also a ValueError; nothing sent)
"""

from __future__ import annotations

from typing import Optional


class HullError(Exception):
    """A failure talking to the hull controller.

    Attributes:
        message: what happened.
        hint: the likely cause and what to check, or ``None``.
        cause: the cause's name, as the ``hull`` CLI's JSON error object has it
            (``open``, ``i2c``, ``pec``, ``not_ready``, ``unsupported``, ``refused``, ...).
        exit_code: the ``hull`` CLI's exit code for it (1 protocol, 2 usage, 3 bus).
    """

    def __init__(
        self,
        message: str,
        hint: Optional[str] = None,
        cause: str = "",
        exit_code: int = 1,
    ) -> None:
        super().__init__(message if hint is None else f"{message} (hint: {hint})")
        self.message = message
        self.hint = hint
        self.cause = cause
        self.exit_code = exit_code


class BusError(HullError):
    """The I2C device cannot be opened, or a transaction failed (no acknowledge, bus fault)."""


class ProtocolError(HullError):
    """The controller could not answer as asked."""


class PecError(ProtocolError):
    """A response's PEC byte did not match: the response was discarded."""


class NotReadyError(ProtocolError):
    """No response with the query's code: not rendered yet (call again), or unknown to it."""


class UnsupportedError(ProtocolError):
    """The controller lacks the extension the call needs (0xF2 capabilities): nothing sent."""


class RejectedError(ProtocolError):
    """The controller answered, but not as asked: the cannon not ready, E-stop still latched."""


class UnexpectedResponseError(ProtocolError):
    """A response that does not fit the query (e.g. another master's telemetry fields)."""


class InvalidArgument(HullError, ValueError):
    """An argument out of the protocol's range: nothing was sent."""
