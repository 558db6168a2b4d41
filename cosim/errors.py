"""The errors a user can fix, at the bottom of cosim so every layer can raise them.

Each is printed by the CLI as one line (``droopmpc: <message>``, exit status 2)
and recorded as the task's error by a campaign; :data:`USER_ERRORS` is the
tuple of them, the controller's and the plant's included.
"""

from __future__ import annotations

from controller import ParameterError
from plant import PlantBuildError, PlantError
from sitedata.data import DataError


class UserError(Exception):
    """A problem the user can fix; printed as one line, exit status 2."""


class ConfigError(ValueError):
    """The experiment configuration is invalid; the message names the key."""


class RunFolderError(RuntimeError):
    """The run folder cannot be used as asked; the message says why."""


class Interrupted(BaseException):  # noqa: N818 (like KeyboardInterrupt: not an Exception)
    """SIGINT or SIGTERM arrived; the run stops as ``interrupted`` and can be resumed.

    A BaseException, so that no ``except Exception`` (a solver fallback) swallows it."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(f"signal {signum}")

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


USER_ERRORS: tuple[type[BaseException], ...] = (
    UserError, ConfigError, ParameterError, DataError, RunFolderError, PlantBuildError,
    PlantError)
