"""The policies shipped with hoic: one trained policy per bundled object."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from hoic.errors import AssetError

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
