"""The policies shipped with hoic: one trained policy per bundled object."""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

from hoic.errors import AssetError, ConfigError

BUNDLED_POLICY_PACKAGE = "hoic.policy.bundled"
"""The package folder that holds the bundled policies."""


def bundled_policy_path(object_name: str) -> Path:
    """The bundled policy of an object, as a path without suffix (for `Policy.load`).

    Raises:
        AssetError: No policy for that object is shipped with this installation.
    """
    folder = Path(str(resources.files(BUNDLED_POLICY_PACKAGE)))
    base = folder / object_name
    if not base.with_suffix(".json").is_file() or not base.with_suffix(".safetensors").is_file():
        shipped = sorted(p.stem for p in folder.glob("*.json"))
        raise AssetError(
            f"no bundled policy for object {object_name!r} in {folder} (shipped: "
            f"{', '.join(shipped) or 'none'}); fix: pass a policy trained with `hoic train` and "
            "exported with `hoic policy export`"
        )
    return base


def object_policy(object_name: str, folder: Path | None) -> Path:
    """An object's policy (without suffix): ``folder/OBJECT``, or the bundled one without
    `folder`.

    Raises:
        ConfigError: ``folder/OBJECT.json`` or ``.safetensors`` is missing.
        AssetError: No policy of the object is shipped (without `folder`).
    """
    if folder is None:
        return bundled_policy_path(object_name)
    base = folder / object_name
    for path in (base.with_suffix(".json"), base.with_suffix(".safetensors")):
        if not path.is_file():
            raise ConfigError(
                f"policies = {str(folder)!r} holds no {path.name}; fix: export the "
                f"{object_name} policy there (hoic policy export RUN --out {base})"
            )
    return base


def resolve_policy(spec: str | os.PathLike[str]) -> Path:
    """A policy given as a file (``NAME``, ``NAME.json`` or ``NAME.safetensors``) or as the name
    of an object whose policy is bundled (e.g. ``box``); a file of that name comes first."""
    path = Path(spec)
    stem = path.with_suffix("") if path.suffix in (".json", ".safetensors") else path
    if stem.with_suffix(".json").is_file() or len(path.parts) != 1:
        return path
    folder = Path(str(resources.files(BUNDLED_POLICY_PACKAGE)))
    return bundled_policy_path(str(spec)) if (folder / f"{spec}.json").is_file() else path
