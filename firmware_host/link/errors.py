"""Errors of the Zenoh link (issue 6).

::

    LinkError                     any failure of the gaitd Zenoh link outside the tick
     ├── LinkConfigError          the ``[zenoh]`` table, a CLI override or a Zenoh config
     │   (ValueError)             file is invalid (unknown key, bad endpoint, missing file)
     ├── LinkOpenError (OSError)  the session could not be opened (endpoint already in use,
     │                            certificate file unreadable, nothing reachable)
     └── CommandTimeoutError      an operator's command got no reply in time (robot down,
         (TimeoutError)           unreachable, or the robot's access control denies it)

A command a robot refuses is not an exception on either side: the robot answers it with an
error reply (:class:`firmware_host.link.commands.CommandError` carries the reason inside
the robot) and the operator receives that reply as data.
"""

from __future__ import annotations


class LinkError(Exception):
    """Base of every gaitd Zenoh link failure."""


class LinkConfigError(LinkError, ValueError):
    """The link configuration is invalid; the message names the source and the key."""


class LinkOpenError(LinkError, OSError):
    """The Zenoh session could not be opened or reached nobody."""


class CommandTimeoutError(LinkError, TimeoutError):
    """No robot answered a command within the operator's timeout."""
