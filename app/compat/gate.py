"""Version gate of the framework patches in :mod:`app.compat`.

Each patch reaches into a framework's internals, so it is applied only on the versions it was tested
on (:data:`TESTED`, the same ranges as ``[tool.imc-pid.tested]`` in pyproject.toml). On any other
version, or when ``IMC_COMPAT_OFF`` names it, the patch is skipped with one warning line and the
framework's own behaviour stays: the dashboard works, with whatever the patch fixed left unfixed.

``IMC_COMPAT_OFF`` is a comma-separated list of patch names (the module names in this package,
e.g. ``panel_text_update``) or ``all``: after an upgrade it shows which tests need which patch.
"""

from __future__ import annotations

import logging
import os
import re
from collections.abc import Callable
from importlib.metadata import PackageNotFoundError, version
from typing import Any

log = logging.getLogger("app.compat")

#: Lowest and highest tested version (both included) of each patched framework.
TESTED: dict[str, tuple[str, str]] = {"panel": ("1.9.4", "1.9.4"), "bokeh": ("3.9.2", "3.9.2")}


def release(text: str) -> tuple[int, ...]:
    """The numeric release of a version string: ``"3.9.2.dev1"`` -> ``(3, 9, 2)``.

    Examples
    --------
    >>> release("1.9.4")
    (1, 9, 4)
    """
    parts = []
    for piece in text.split("."):
        digits = re.match(r"\d*", piece).group()  # type: ignore[union-attr]
        if not digits:
            break
        parts.append(int(digits))
        if digits != piece:  # "0rc1": a pre-release of 0, nothing after it
            break
    return tuple(parts)


def installed(package: str) -> str | None:
    """The installed version of ``package`` (``None`` if it is not installed)."""
    try:
        return version(package)
    except PackageNotFoundError:
        return None


def applies(patch: str, package: str, unfixed: str) -> bool:
    """Whether the patch ``patch`` of ``package`` is applied in this process.

    Called once per patch, when its module is imported; a skipped patch logs one warning line
    saying what stays unfixed.

    Parameters
    ----------
    patch : str
        The patch's name (its module's name in this package).
    package : str
        The framework it patches, a key of :data:`TESTED`.
    unfixed : str
        What goes wrong without the patch, for the warning line.

    Examples
    --------
    >>> applies("panel_text_update", "panel", "text panes resend every property")  # doctest: +SKIP
    True
    """
    off = {name.strip() for name in os.environ.get("IMC_COMPAT_OFF", "").split(",") if name.strip()}
    if patch in off or "all" in off:
        log.warning("app.compat.%s skipped (IMC_COMPAT_OFF), so %s", patch, unfixed)
        return False
    low, high = TESTED[package]
    found = installed(package)
    if found is None or not release(low) <= release(found) <= release(high):
        log.warning("app.compat.%s skipped: %s %s is not a tested version (%s to %s), so %s", patch, package,
                    found, low, high, unfixed)
        return False
    return True


def replace_once(owner: Any, name: str, marker: str, make: Callable[[Any], Any]) -> None:
    """Replace ``owner.<name>`` by ``make(original)``, unless the replacement marked ``marker`` is there.

    The shape every server-side wrapper of this package installs itself with: installing twice
    replaces once, the replacement carries ``marker`` (set to ``True``) and keeps the original as
    ``__wrapped__`` (what the tests reach it by).

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> owner = SimpleNamespace(f=lambda x: x)
    >>> for _ in range(2):
    ...     replace_once(owner, "f", "_doubled", lambda f: lambda x: 2 * f(x))
    >>> owner.f(3), owner.f.__wrapped__(3)
    (6, 3)
    """
    original = getattr(owner, name)
    if getattr(original, marker, False):
        return
    replacement = make(original)
    setattr(replacement, marker, True)
    replacement.__wrapped__ = original
    setattr(owner, name, replacement)
