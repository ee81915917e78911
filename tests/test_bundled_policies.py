"""The policies shipped with hoic and how a policy argument resolves to a file."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

from hoic.errors import AssetError
from hoic.policy import Policy
from hoic.policy.bundled_policies import (
    BUNDLED_POLICY_PACKAGE,
    bundled_policy_path,
    resolve_policy,
)
from hoic.policy.io import _with_fields_added_later
from hoic.train.trainer import preset_config

SHIPPED = ("box", "bottle", "banana")
MAX_BYTES = 10 * 1024 * 1024


@pytest.mark.parametrize("name", SHIPPED)
def test_every_bundled_object_has_a_loadable_policy_of_at_most_10_mb(name: str) -> None:
    base = bundled_policy_path(name)
    assert base.with_suffix(".safetensors").stat().st_size <= MAX_BYTES
    policy = Policy.load(base)
    assert policy.object_name == name
    training = policy.meta["training"]
    assert training["samples"] >= 1_000_000 and training["git_commit"]
    # the fidelity design: no compensation wrench at all, the preset's env exactly
    assert not policy.env_config.action.compensation
    assert policy.env_config == preset_config("fidelity").run_env
    assert resolve_policy(name) == base
    card = (base.parent / "MODEL_CARD.md").read_text(encoding="utf-8")
    assert f"| {name} |" in card and f"{training['samples']:,}" in card


def test_a_file_comes_before_a_bundled_name(
    untrained_box_policy: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert resolve_policy(untrained_box_policy) == untrained_box_policy
    json_file = untrained_box_policy.with_suffix(".json")
    assert resolve_policy(json_file) == json_file
    # a file called `box` in the working folder wins over the shipped box policy
    meta = json.loads(json_file.read_text(encoding="utf-8"))
    (tmp_path / "box.json").write_text(json.dumps(meta), encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    assert resolve_policy("box") == Path("box")
    # neither a file nor a bundled object: the path comes back for Policy.load to report
    assert resolve_policy("no_such_policy") == Path("no_such_policy")
    assert resolve_policy(os.path.join("folder", "box")) == Path("folder", "box")


def test_an_unknown_object_names_the_shipped_ones() -> None:
    with pytest.raises(AssetError, match=r"'mug'.*shipped: .*box") as error:
        bundled_policy_path("mug")
    assert BUNDLED_POLICY_PACKAGE.split(".")[-1] in str(error.value)


def test_a_policy_file_without_the_later_settings_loads_with_the_values_it_was_trained_with(
    untrained_box_policy: Path, tmp_path: Path
) -> None:
    """A file written before the grip, the smoothing and the scene's cone existed gets the
    values that applied then (the authors'), whatever today's defaults; values a file has stay."""
    meta = json.loads(untrained_box_policy.with_suffix(".json").read_text(encoding="utf-8"))
    env = meta["env"]
    for section, key in (("scene", "cone"), ("scene", "impratio"), ("action", "grip")):
        del env[section][key]
    del env["reward"]["w_orel"], env["curriculum"]["termination_end"]
    del env["push_out_start"], env["smoothing_window"]
    env["reward"]["k_opos"] = 33.0
    old = tmp_path / "old"
    shutil.copy(untrained_box_policy.with_suffix(".safetensors"), old.with_suffix(".safetensors"))
    old.with_suffix(".json").write_text(json.dumps(meta), encoding="utf-8")
    config = Policy.load(old).env_config
    assert config.scene.cone.value == "pyramidal" and config.scene.impratio == 1.0
    assert config.action.grip == 0.0 and config.reward.w_orel == 0.0
    assert config.curriculum.termination_end == 0
    assert not config.push_out_start and config.smoothing_window == 1
    assert config.reward.k_opos == 33.0  # what the file has is kept
    # the filling itself, on values that differ from today's defaults
    filled = _with_fields_added_later(
        {"action": {"grip": 0.2}, "smoothing_window": 9},
        {"action": {"grip": 0.0, "lead_targets": False}, "smoothing_window": 1, "x": 3},
    )
    assert filled == {"action": {"grip": 0.2, "lead_targets": False}, "smoothing_window": 9, "x": 3}
