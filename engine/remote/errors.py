"""Errors of the cell server's wire (the device errors themselves cross it unchanged)."""

from __future__ import annotations

from ..errors import BadInput, ControllerLost, EngineError


class ServerGone(ControllerLost):
    """The connection to the cell server broke (the server stopped, crashed or stalled).

    The server keeps the cell safe; the client's next request opens a new connection.
    """


class ServerStalled(ServerGone):
    """The cell server did not answer in time; the connection was closed (never reused, so a
    late answer cannot be taken for the answer to a later request).

    A command refused because of it exits as ``busy`` (try again when the server answers)."""

    kind = "busy"


class NotOffered(BadInput):
    """A client named a device, method or request the cell server does not offer (nothing
    beyond the port and capability Protocols can be called through the wire)."""


class UnsafePath(EngineError):
    """The cell server's socket folder or socket exists but is not the user's own (another
    user's, a symbolic link): it is never used (:mod:`engine.remote.runtime`)."""
