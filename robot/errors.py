"""Errors raised by the generator.

Every error that comes from a user's input names the file and the field, so a
message reads like ``robot.toml: [clf].epsilon: must be > 0, got -1``.
"""

from __future__ import annotations

from pathlib import Path


class FeasctrlError(Exception):
    """Base class of every error the toolchain raises on purpose."""


class InputError(FeasctrlError):
    """A user's input (spec or URDF) is refused.

    Parameters
    ----------
    path:
        The file the bad value is in.
    field:
        Where in the file, e.g. ``[clf].epsilon`` or ``joint 'knee'``.
    message:
        What is wrong, and what was expected.
    """

    def __init__(self, path: str | Path, field: str, message: str):
        self.path = Path(path)
        self.field = field
        self.message = message
        super().__init__(f"{self.path}: {field}: {message}")


class SpecError(InputError):
    """The robot spec file (``robot.toml``) is refused."""


class UrdfError(InputError):
    """The URDF is refused (by Pinocchio, or by what the generator supports)."""


class GenerationError(FeasctrlError):
    """A step of code generation failed for a reason that is not the input's."""
