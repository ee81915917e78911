"""Built-in object meshes, mass properties, and the cached convex decomposition."""

from __future__ import annotations

import json
from pathlib import Path

import coacd
import numpy as np
import pytest
import trimesh

from hoic.assets import decompose as decompose_module
from hoic.assets.catalog import format_object_table, list_objects, load_object
from hoic.assets.decompose import cache_key, decompose, entry_dir
from hoic.assets.meshes import banana_mesh, bottle_mesh, box_mesh
from hoic.assets.objects import box_inertia, mesh_mass_properties
from hoic.config import DecompositionConfig
from hoic.errors import AssetError

TARGET_EXTENTS_MM = {
    "box": (33.0, 53.0, 98.0),
    "bottle": (65.0, 65.0, 131.0),
    "banana": (40.0, 73.0, 191.0),
}
MESHES = {"box": box_mesh, "bottle": bottle_mesh, "banana": banana_mesh}
AUTHORS_MASSES = {"box": 0.02143, "bottle": 0.0498, "banana": 0.0283}
CHEAP = DecompositionConfig(
    threshold=0.2, max_convex_hull=4, preprocess_resolution=20, resolution=500, mcts_iterations=10
)
"""Fast decomposition parameters for cache tests."""
REAL_RUN_COACD = coacd.run_coacd


def _small_banana() -> trimesh.Trimesh:
    return banana_mesh(rings=12, ring_points=8)


def _forbid_coacd(monkeypatch: pytest.MonkeyPatch) -> None:
    def fail(*args: object, **kwargs: object) -> None:
        raise AssertionError("CoACD ran although the decomposition was cached")

    monkeypatch.setattr(coacd, "run_coacd", fail)


@pytest.fixture
def private_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    cache = tmp_path / "cache"
    monkeypatch.setenv("HOIC_CACHE_DIR", str(cache))
    return cache


@pytest.mark.parametrize("name", sorted(MESHES))
def test_builtin_mesh_is_a_closed_solid_of_the_target_size(name: str) -> None:
    mesh = MESHES[name]()
    assert mesh.is_watertight
    assert mesh.is_winding_consistent
    assert mesh.volume > 0
    assert len(mesh.faces) <= 4000
    np.testing.assert_allclose(mesh.extents * 1000, TARGET_EXTENTS_MM[name], atol=1.0)
    np.testing.assert_allclose(mesh.bounds.mean(axis=0), 0.0, atol=1e-12)
    assert int(np.argmax(mesh.extents)) == 2  # long axis along z


@pytest.mark.parametrize("name", sorted(MESHES))
def test_builtin_mesh_is_deterministic(name: str) -> None:
    first, second = MESHES[name](), MESHES[name]()
    np.testing.assert_array_equal(first.vertices, second.vertices)
    np.testing.assert_array_equal(first.faces, second.faces)


def test_bottle_has_a_neck_and_banana_is_curved() -> None:
    bottle = bottle_mesh()
    top = bottle.vertices[bottle.vertices[:, 2] > bottle.bounds[1, 2] - 0.01]
    assert np.hypot(top[:, 0], top[:, 1]).max() == pytest.approx(0.0145, abs=1e-4)
    banana = banana_mesh()
    # The middle of the banana lies on the convex side: far from its bounding-box centre in y.
    middle = banana.vertices[np.abs(banana.vertices[:, 2]) < 0.01]
    ends = banana.vertices[np.abs(banana.vertices[:, 2]) > 0.08]
    assert middle[:, 1].mean() < ends[:, 1].mean() - 0.02


@pytest.mark.parametrize("name", sorted(MESHES))
def test_builtin_masses_are_the_authors(name: str) -> None:
    assert load_object(name).mass == AUTHORS_MASSES[name]


@pytest.mark.parametrize("name", sorted(MESHES))
def test_builtin_inertia_is_physical(name: str) -> None:
    asset = load_object(name)
    inertia = asset.inertia
    assert inertia.shape == (3, 3)
    np.testing.assert_allclose(inertia, inertia.T, rtol=0, atol=1e-15)
    principal = np.linalg.eigvalsh(inertia)
    assert (principal > 0).all()
    for i in range(3):
        assert principal[i] <= principal[(i + 1) % 3] + principal[(i + 2) % 3]
    np.testing.assert_allclose(asset.extents * 1000, TARGET_EXTENTS_MM[name], atol=1.0)
    # The centre of mass lies well inside the bounding box.
    assert (np.abs(asset.com) < asset.extents / 4).all()


def test_box_is_an_exact_primitive() -> None:
    asset = load_object("box")
    sx, sy, sz = 0.033, 0.053, 0.098
    m = 0.02143
    expected = np.diag([sy**2 + sz**2, sx**2 + sz**2, sx**2 + sy**2]) * m / 12
    np.testing.assert_allclose(asset.inertia, expected, rtol=1e-12)
    # The authors' principal inertia (kg·m²), rounded to three digits.
    np.testing.assert_allclose(np.diag(asset.inertia), [2.22e-5, 1.91e-5, 6.96e-6], rtol=5e-3)
    np.testing.assert_array_equal(asset.com, np.zeros(3))
    assert asset.box_half_size == pytest.approx((0.0165, 0.0265, 0.049))
    assert asset.convex_parts == ()
    assert asset.source == "builtin"


def test_mesh_mass_properties_match_the_box_formula_and_ignore_position() -> None:
    mesh = box_mesh()
    mesh.apply_translation([0.1, -0.2, 0.3])
    com, inertia = mesh_mass_properties(mesh, 0.5)
    np.testing.assert_allclose(com, [0.1, -0.2, 0.3], atol=1e-12)
    np.testing.assert_allclose(inertia, box_inertia((0.033, 0.053, 0.098), 0.5), atol=1e-15)


def test_mesh_mass_properties_scale_to_the_mass() -> None:
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.05)
    _, inertia = mesh_mass_properties(sphere, 2.0)
    np.testing.assert_allclose(np.diag(inertia), 0.4 * 2.0 * 0.05**2, rtol=0.01)


def test_mesh_mass_properties_reject_an_inside_out_mesh() -> None:
    mesh = box_mesh()
    mesh.invert()
    with pytest.raises(AssetError, match="volume"):
        mesh_mass_properties(mesh, 1.0)


@pytest.mark.parametrize("name", ["bottle", "banana"])
def test_builtin_decomposition_covers_the_mesh(name: str) -> None:
    asset = load_object(name)
    mesh = MESHES[name]()
    assert asset.box_half_size is None
    assert len(asset.convex_parts) >= 2
    volumes = []
    for part in asset.convex_parts:
        hull = trimesh.Trimesh(part.vertices, part.faces, process=False)
        assert hull.is_watertight
        assert hull.volume > 0
        assert part.faces.dtype == np.int32
        volumes.append(hull.volume)
        # Parts stay within the object's bounding box (1 mm slack).
        assert (part.vertices >= mesh.bounds[0] - 1e-3).all()
        assert (part.vertices <= mesh.bounds[1] + 1e-3).all()
    # Measured with CoACD 1.0.14: bottle +0.8 %, banana +4.3 %.
    assert sum(volumes) == pytest.approx(mesh.volume, rel=0.10)


def test_builtin_decomposition_is_read_from_the_cache(monkeypatch: pytest.MonkeyPatch) -> None:
    first = load_object("banana")
    _forbid_coacd(monkeypatch)
    second = load_object("banana")
    assert len(second.convex_parts) == len(first.convex_parts)
    for a, b in zip(first.convex_parts, second.convex_parts, strict=True):
        np.testing.assert_array_equal(a.vertices, b.vertices)
        np.testing.assert_array_equal(a.faces, b.faces)


def test_second_decomposition_is_a_cache_hit(
    private_cache: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    mesh = _small_banana()
    first = decompose(mesh.vertices, mesh.faces, CHEAP)
    assert not first.cache_hit
    folder = entry_dir(first.key)
    assert folder.parent.parent == private_cache
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["part_count"] == len(first.parts)
    assert manifest["coacd_version"] == decompose_module.coacd_version()
    assert manifest["parameters"]["threshold"] == CHEAP.threshold
    assert manifest["total_part_volume"] == pytest.approx(sum(manifest["part_volumes"]))
    assert manifest["mesh_volume"] == pytest.approx(mesh.volume)
    # Only the entry itself is left: no staging folders.
    assert [p.name for p in folder.parent.iterdir()] == [first.key]

    _forbid_coacd(monkeypatch)
    second = decompose(mesh.vertices, mesh.faces, CHEAP)
    assert second.cache_hit
    assert second.key == first.key
    for a, b in zip(first.parts, second.parts, strict=True):
        np.testing.assert_array_equal(a.vertices, b.vertices)
        np.testing.assert_array_equal(a.faces, b.faces)


def test_cache_key_depends_on_mesh_and_parameters() -> None:
    mesh = _small_banana()
    key = cache_key(mesh.vertices, mesh.faces, CHEAP)
    assert key == cache_key(mesh.vertices.copy(), mesh.faces.astype(np.int32), CHEAP)
    other = DecompositionConfig(**{**CHEAP.__dict__, "seed": 1})
    assert cache_key(mesh.vertices, mesh.faces, other) != key
    assert cache_key(mesh.vertices * 1.001, mesh.faces, CHEAP) != key


def _truncate_parts(folder: Path) -> None:
    data = (folder / "parts.npz").read_bytes()
    (folder / "parts.npz").write_bytes(data[: len(data) // 2])


def _drop_manifest(folder: Path) -> None:
    (folder / "manifest.json").unlink()


def _garble_manifest(folder: Path) -> None:
    (folder / "manifest.json").write_text("{not json")


def _wrong_part_count(folder: Path) -> None:
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["part_count"] += 1
    (folder / "manifest.json").write_text(json.dumps(manifest))


@pytest.mark.parametrize(
    "corrupt", [_truncate_parts, _drop_manifest, _garble_manifest, _wrong_part_count]
)
def test_corrupt_cache_entry_is_recomputed(private_cache: Path, corrupt: object) -> None:
    mesh = _small_banana()
    first = decompose(mesh.vertices, mesh.faces, CHEAP)
    corrupt(entry_dir(first.key))  # type: ignore[operator]
    again = decompose(mesh.vertices, mesh.faces, CHEAP)
    assert not again.cache_hit
    assert len(again.parts) == len(first.parts)
    assert decompose(mesh.vertices, mesh.faces, CHEAP).cache_hit


def test_degenerate_parts_are_dropped(private_cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    solid = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    flat = np.array([[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0], [0.01, 0.01, 0]], dtype=float)
    sliver = np.array([[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0], [0, 0, 1e-9]], dtype=float)
    triangles = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])
    returned = [(flat, triangles), (solid.vertices, solid.faces), (sliver, triangles)]
    monkeypatch.setattr(coacd, "run_coacd", lambda *args, **kwargs: returned)
    result = decompose(solid.vertices, solid.faces, CHEAP)
    assert len(result.parts) == 1
    assert result.manifest["dropped_parts"] == 2
    np.testing.assert_allclose(result.manifest["part_volumes"], [8e-6])


def test_decomposition_without_any_solid_part_is_an_error(
    private_cache: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    flat = np.array([[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0]], dtype=float)
    returned = [(flat, np.array([[0, 1, 2]]))]
    monkeypatch.setattr(coacd, "run_coacd", lambda *args, **kwargs: returned)
    solid = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    with pytest.raises(AssetError, match="none encloses a volume"):
        decompose(solid.vertices, solid.faces, CHEAP)
    assert not (private_cache / "coacd").exists()


def test_malformed_mesh_arrays_are_rejected() -> None:
    mesh = _small_banana()
    with pytest.raises(AssetError, match="vertices"):
        decompose(mesh.vertices[:, :2], mesh.faces, CHEAP)
    with pytest.raises(AssetError, match="faces"):
        decompose(mesh.vertices, mesh.faces + len(mesh.vertices), CHEAP)


def test_unknown_object_lists_the_known_names() -> None:
    with pytest.raises(AssetError) as info:
        load_object("teapot")
    message = str(info.value)
    assert "'teapot'" in message
    for name in ("box", "bottle", "banana"):
        assert name in message
    assert "hoic assets import" in message


def test_listing_reports_cached_part_counts_only(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, hoic_cache_dir: Path
) -> None:
    monkeypatch.setenv("HOIC_CACHE_DIR", str(tmp_path / "empty-cache"))
    _forbid_coacd(monkeypatch)
    infos = {info.name: info for info in list_objects()}
    assert list(infos) == ["box", "bottle", "banana"]
    assert infos["box"].collision == "box primitive"
    assert infos["banana"].collision == "CoACD convex parts (not computed yet)"
    assert infos["banana"].kind == "builtin"
    assert infos["banana"].mass == AUTHORS_MASSES["banana"]
    np.testing.assert_allclose(np.array(infos["bottle"].extents) * 1000, (65, 65, 131), atol=1)

    monkeypatch.setattr(coacd, "run_coacd", REAL_RUN_COACD)
    monkeypatch.setenv("HOIC_CACHE_DIR", str(hoic_cache_dir))
    parts = len(load_object("banana").convex_parts)
    _forbid_coacd(monkeypatch)
    infos = {info.name: info for info in list_objects()}
    assert infos["banana"].collision == f"CoACD, {parts} convex parts"


def test_object_table_has_one_row_per_object(monkeypatch: pytest.MonkeyPatch) -> None:
    _forbid_coacd(monkeypatch)
    table = format_object_table(list_objects())
    lines = table.splitlines()
    assert len(lines) == 4
    assert lines[0].split()[:2] == ["name", "kind"]
    box_row = next(line for line in lines if line.startswith("box "))
    assert "21.4" in box_row
    assert "33.0 × 53.0 × 98.0" in box_row
    assert box_row.endswith("box primitive")
