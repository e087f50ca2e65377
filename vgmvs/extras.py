"""Optional extras a component needs (``pip install "vgmvs[franka]"``): whether they are installed, and the
one-line error that names the install command when they are not.

A component class declares ``extra: ClassVar[Extra]``; ``vgmvs plugins`` shows it, and the component's config
class calls ``require`` in a validator so ``vgmvs validate`` and ``vgmvs run`` stop at the config, not deep in a
hardware driver. Only ``importlib.util.find_spec`` is used: nothing heavy is imported to answer.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass


@dataclass(frozen=True)
class Extra:
    """A pip extra of vgmvs: its name, the modules it provides and the distributions that provide them."""

    name: str  # the extra: vgmvs[name]
    modules: tuple[str, ...]  # top-level modules that must be importable
    distributions: tuple[str, ...]  # what pip installs for them (for the message)

    @property
    def pip(self) -> str:
        return f'pip install "vgmvs[{self.name}]"'

    def missing(self) -> list[str]:
        """Modules of the extra that cannot be found."""
        return [m for m in self.modules if not _findable(m)]

    def installed(self) -> bool:
        return not self.missing()

    def require(self, what: str) -> None:
        """ValueError (a pydantic validator turns it into the config's error line) when the extra is missing."""
        if not self.installed():
            raise ValueError(f"{what} needs {', '.join(self.distributions)}, which is not installed; "
                             f"install it with: {self.pip}")


def _findable(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # a parent package that fails, or sys.modules[name] = None
        return False


def extra_of(cls: type) -> Extra | None:
    """The Extra a component class declares, or None."""
    extra = getattr(cls, "extra", None)
    return extra if isinstance(extra, Extra) else None
