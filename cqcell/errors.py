"""Exception tree of cqcell.

Every error a user can fix derives from :class:`InputError`; the CLI turns it
into exit status 2 and one ``error:`` line. Everything else that derives from
:class:`CqcellError` is an internal failure (exit status 1).
"""

from __future__ import annotations


class CqcellError(Exception):
    """Base class of every error raised by cqcell."""


class InputError(CqcellError):
    """Bad input or bad parameters: the message says what to change."""


class ReadError(InputError):
    """An input file that cannot be read as what it claims to be."""


class MeshError(CqcellError):
    """The surface mesh stage could not build a valid mesh."""


class OffsetError(InputError):
    """The offset cannot be built for these parameters (e.g. too large)."""


class TemplateError(InputError):
    """A unit-cell template that does not validate, or an unknown cell."""


class CadError(CqcellError):
    """The CAD kernel failed or produced an invalid solid."""


class ExportError(CqcellError):
    """An output failed its verification before it was written."""


class ResourceError(InputError):
    """The job would exceed the machine or a configured limit."""
