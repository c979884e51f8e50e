"""What an emulated run may do, decided before anything is created (root on Linux).

* **Node names**: two nodes whose names map to one namespace name (``Base Station`` / ``Base_Station``)
  refuse the run (:func:`check_names`).
* **Scenario apps** (``network.emulation.apps``) are programs named by a *file*, started as root would start
  them. They run only when the user asked on the command line (:func:`apps_allowed`): ``skyemu run
  --allow-apps``, or ``--network emu`` typed by the user (run options ``{"allow_apps": True}`` /
  ``{"network": "emu"}`` from Python). A scenario that only sets ``network.mode: "emu"`` in the file does not
  count.
* **App users**: each app runs as ``user`` (name or uid; default :data:`DEFAULT_APP_USER`, root only with
  ``user: "root"`` / ``"0"``). :func:`resolve_user` gives ``(uid, gid, home)``; ``nsenter -S uid -G gid``
  switches to it after entering the namespace (supplementary groups and capabilities dropped).
"""

from __future__ import annotations

import pwd
from collections.abc import Mapping, Sequence
from typing import Any

DEFAULT_APP_USER = "nobody"


def check_names(names: Sequence[str]) -> None:
    """Raise :class:`~skyemu.ext.errors.SetupError` if two node names map to one kernel name."""
    from skyemu.ext.errors import SetupError
    from skyemu.net.emu.checks import kernel_name_collisions

    problems = kernel_name_collisions(list(names), [])
    if problems:
        raise SetupError(problems[0][1])


def apps_allowed(options: Mapping[str, Any]) -> bool:
    """True when the run's options carry the user's consent to start scenario apps."""
    return bool(options.get("allow_apps")) or options.get("network") == "emu"


def check_apps(apps: Sequence[Any], options: Mapping[str, Any]) -> None:
    """Raise :class:`SetupError` if ``apps`` (``EmuApp`` objects) may not run or name unknown users."""
    from skyemu.ext.errors import SetupError

    if not apps:
        return
    if not apps_allowed(options):
        listed = "; ".join(f"{a.node}: {' '.join(a.cmd)}" for a in apps[:3]) + (" …" if len(apps) > 3 else "")
        raise SetupError(
            f"the scenario asks to start {len(apps)} program(s) inside emulated nodes ({listed}); they run "
            "only if you allow it: pass --allow-apps (or --network emu) to skyemu run"
        )
    for k, a in enumerate(apps):
        try:
            resolve_user(getattr(a, "user", None))
        except LookupError as e:
            raise SetupError(f"network.emulation.apps[{k}].user: {e}") from None


def resolve_user(user: str | int | None) -> tuple[int, int, str]:
    """``(uid, gid, home)`` of ``user`` (a name or a numeric uid; None → :data:`DEFAULT_APP_USER`)."""
    spec = DEFAULT_APP_USER if user is None else str(user)
    try:
        pw = pwd.getpwuid(int(spec)) if spec.isdigit() else pwd.getpwnam(spec)
    except (KeyError, OverflowError):
        raise LookupError(
            f"no user {spec!r} on this machine; name an existing user (default {DEFAULT_APP_USER!r}, "
            "'root' to run as root)"
        ) from None
    return pw.pw_uid, pw.pw_gid, pw.pw_dir


__all__ = ["DEFAULT_APP_USER", "apps_allowed", "check_apps", "check_names", "resolve_user"]
