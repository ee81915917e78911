"""Importing user meshes: normalisation, repair, validation, storage and the library view."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import coacd
import numpy as np
import pytest
import trimesh

from hoic.assets.catalog import format_object_table, list_objects, load_object
from hoic.assets.decompose import entry_dir
from hoic.assets.importer import import_mesh, load_imported
from hoic.assets.meshes import banana_mesh
from hoic.assets.objects import box_inertia
from hoic.errors import AssetError
from hoic.paths import imported_object_names, imported_objects_dir

SIZE = (0.04, 0.06, 0.08)
"""Edge lengths of the test box (m)."""


def _box(size: tuple[float, float, float] = SIZE, offset: float = 0.0) -> trimesh.Trimesh:
    mesh = trimesh.creation.box(extents=size)
    mesh.apply_translation([offset, -offset, 2 * offset])
    return mesh


def _write(mesh: trimesh.Trimesh, path: Path) -> Path:
    mesh.export(path)
    return path


def _forbid_coacd(monkeypatch: pytest.MonkeyPatch) -> None:
    def fail(*args: object, **kwargs: object) -> None:
        raise AssertionError("CoACD ran although the decomposition was cached")

    monkeypatch.setattr(coacd, "run_coacd", fail)


@pytest.mark.parametrize("suffix", [".obj", ".stl", ".ply"])
def test_import_writes_a_centred_object(tmp_path: Path, suffix: str) -> None:
    source = _write(_box(offset=0.3), tmp_path / f"crate{suffix}")
    result = import_mesh(source, "crate", mass=0.2)

    assert result.object_dir == imported_objects_dir() / "crate"
    record = json.loads((result.object_dir / "object.json").read_text())
    assert record["name"] == "crate"
    assert record["mass"] == 0.2
    assert record["units"] == "m"
    assert record["scale"] == 1.0
    assert record["source_file"] == f"crate{suffix}"
    assert record["source_sha256"] == hashlib.sha256(source.read_bytes()).hexdigest()
    np.testing.assert_allclose(record["extents"], SIZE, atol=1e-6)
    assert record["part_count"] == len(result.asset.convex_parts) >= 1
    assert (entry_dir(record["decomposition_key"]) / "manifest.json").is_file()
    assert (result.object_dir / "mesh.npz").is_file()

    asset = result.asset
    np.testing.assert_allclose(asset.visual_vertices.min(axis=0), -np.array(SIZE) / 2, atol=1e-6)
    np.testing.assert_allclose(asset.com, 0.0, atol=1e-6)
    np.testing.assert_allclose(asset.inertia, box_inertia(SIZE, 0.2), rtol=1e-4, atol=1e-12)
    assert asset.box_half_size is None
    assert asset.source == record["source_sha256"]


def test_imported_object_is_loaded_and_listed(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    source = _write(_box(), tmp_path / "crate.stl")
    imported = import_mesh(source, "crate", mass=0.2).asset

    _forbid_coacd(monkeypatch)  # loading reads the decomposition from the cache
    loaded = load_object("crate")
    assert loaded.name == "crate"
    assert loaded.mass == 0.2
    np.testing.assert_array_equal(loaded.visual_vertices, imported.visual_vertices)
    np.testing.assert_allclose(loaded.inertia, imported.inertia)
    assert len(loaded.convex_parts) == len(imported.convex_parts)

    infos = {info.name: info for info in list_objects()}
    assert list(infos)[-1] == "crate"
    assert infos["crate"].kind == "imported"
    assert infos["crate"].mass == 0.2
    np.testing.assert_allclose(infos["crate"].extents, SIZE, atol=1e-6)
    assert infos["crate"].collision == "1 convex part"
    crate_row = next(
        r for r in format_object_table(list(infos.values())).splitlines() if "crate" in r
    )
    assert "imported" in crate_row
    assert "40.0 × 60.0 × 80.0" in crate_row


def test_second_import_of_the_same_mesh_is_a_cache_hit(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    mesh = banana_mesh(rings=16, ring_points=12)
    source = _write(mesh, tmp_path / "fruit.ply")
    first = import_mesh(source, "fruit", mass=0.1)
    _forbid_coacd(monkeypatch)
    second = import_mesh(source, "fruit_copy", mass=0.3)
    assert second.cache_hit
    assert len(second.asset.convex_parts) == len(first.asset.convex_parts)
    assert imported_object_names() == ["fruit", "fruit_copy"]


def test_reimport_replaces_the_object(tmp_path: Path) -> None:
    import_mesh(_write(_box(), tmp_path / "a.stl"), "crate", mass=0.2)
    bigger = _write(_box((0.05, 0.06, 0.09)), tmp_path / "b.stl")
    import_mesh(bigger, "crate", mass=0.4)
    record = json.loads((imported_objects_dir() / "crate" / "object.json").read_text())
    assert record["mass"] == 0.4
    assert record["source_file"] == "b.stl"
    assert load_object("crate").mass == 0.4
    np.testing.assert_allclose(load_object("crate").extents, (0.05, 0.06, 0.09), atol=1e-6)
    assert sorted(p.name for p in imported_objects_dir().iterdir()) == ["crate"]
    staging = imported_objects_dir().parent / ".objects-staging"
    assert not staging.exists() or not any(staging.iterdir())


def test_two_metre_mesh_is_rejected_with_its_extent(tmp_path: Path) -> None:
    source = _write(_box((2.0, 0.5, 0.5)), tmp_path / "car.stl")
    with pytest.raises(AssetError) as info:
        import_mesh(source, "car", mass=1.0)
    message = str(info.value)
    assert "largest extent is 2 m" in message
    assert "--scale" in message
    assert imported_object_names() == []


def test_millimetre_mesh_needs_units_mm(tmp_path: Path) -> None:
    source = _write(_box((40.0, 60.0, 100.0)), tmp_path / "crate_mm.obj")
    with pytest.raises(AssetError) as info:
        import_mesh(source, "crate", mass=0.2)
    message = str(info.value)
    assert "100 m" in message
    assert "--units mm" in message
    assert imported_object_names() == []

    result = import_mesh(source, "crate", mass=0.2, units="mm")
    np.testing.assert_allclose(result.asset.extents, (0.04, 0.06, 0.1), atol=1e-6)
    assert json.loads((result.object_dir / "object.json").read_text())["units"] == "mm"


def test_scale_is_applied_after_units(tmp_path: Path) -> None:
    source = _write(_box((4.0, 6.0, 10.0)), tmp_path / "crate_cm.stl")
    result = import_mesh(source, "crate", mass=0.2, units="mm", scale=10.0)
    np.testing.assert_allclose(result.asset.extents, (0.04, 0.06, 0.1), atol=1e-6)


def test_metre_mesh_declared_as_mm_suggests_units_m(tmp_path: Path) -> None:
    source = _write(_box(), tmp_path / "crate.stl")
    with pytest.raises(AssetError, match=r"--units m\b"):
        import_mesh(source, "crate", mass=0.2, units="mm")


def test_open_mesh_is_rejected_with_the_failed_check(tmp_path: Path) -> None:
    cup = trimesh.creation.cylinder(radius=0.03, height=0.08, sections=32)
    cup.update_faces(cup.face_normals[:, 2] < 0.9)  # remove the top cap: a 32-edge hole
    cup.remove_unreferenced_vertices()
    source = _write(cup, tmp_path / "cup.stl")
    with pytest.raises(AssetError) as info:
        import_mesh(source, "cup", mass=0.1)
    message = str(info.value)
    assert "not watertight" in message
    assert "32 open boundary edges" in message
    assert "modelling tool" in message
    assert imported_object_names() == []


def test_small_holes_and_flipped_faces_are_repaired(tmp_path: Path) -> None:
    mesh = _box()
    normals = mesh.face_normals
    # Remove the whole +x side (a quad hole) and one triangle of the −x side.
    removed = np.concatenate(
        [np.flatnonzero(normals[:, 0] > 0.9), [np.argmax(normals[:, 0] < -0.9)]]
    )
    faces = np.delete(mesh.faces, removed, axis=0)
    faces[::3] = faces[::3, ::-1]  # and flip every third face
    broken = trimesh.Trimesh(mesh.vertices, faces, process=False)
    assert not broken.is_watertight
    result = import_mesh(_write(broken, tmp_path / "broken.ply"), "crate", mass=0.2)
    np.testing.assert_allclose(result.asset.inertia, box_inertia(SIZE, 0.2), rtol=1e-4)
    repaired = trimesh.Trimesh(result.asset.visual_vertices, result.asset.visual_faces)
    assert repaired.is_watertight
    assert repaired.volume == pytest.approx(np.prod(SIZE))


@pytest.mark.parametrize("name", ["Crate", "my-crate", "", "crate.v2", "banana", 7])
def test_bad_names_are_rejected(tmp_path: Path, name: object) -> None:
    source = _write(_box(), tmp_path / "crate.stl")
    with pytest.raises(AssetError, match=r"^name: "):
        import_mesh(source, name, mass=0.2)  # type: ignore[arg-type]


@pytest.mark.parametrize("mass", [0.0, -1.0, float("nan"), float("inf"), "heavy", True])
def test_bad_masses_are_rejected(tmp_path: Path, mass: object) -> None:
    source = _write(_box(), tmp_path / "crate.stl")
    with pytest.raises(AssetError, match=r"^mass: .*kilograms"):
        import_mesh(source, "crate", mass=mass)  # type: ignore[arg-type]


def test_bad_scale_is_rejected(tmp_path: Path) -> None:
    source = _write(_box(), tmp_path / "crate.stl")
    with pytest.raises(AssetError, match=r"^scale: 0.0 is not"):
        import_mesh(source, "crate", mass=0.2, scale=0.0)


def test_unknown_units_are_rejected(tmp_path: Path) -> None:
    source = _write(_box(), tmp_path / "crate.stl")
    with pytest.raises(AssetError, match=r"^units: 'cm' .*m, mm"):
        import_mesh(source, "crate", mass=0.2, units="cm")


def test_missing_file_is_rejected(tmp_path: Path) -> None:
    with pytest.raises(AssetError, match=r"does not exist"):
        import_mesh(tmp_path / "nowhere.stl", "crate", mass=0.2)


def test_unsupported_extension_is_rejected(tmp_path: Path) -> None:
    source = tmp_path / "crate.glb"
    source.write_bytes(b"glTF")
    with pytest.raises(AssetError, match=r"unsupported extension '.glb'.*\.obj, \.stl, \.ply"):
        import_mesh(source, "crate", mass=0.2)


def test_file_without_triangles_is_rejected(tmp_path: Path) -> None:
    source = tmp_path / "notes.obj"
    source.write_text("just some words\n")
    with pytest.raises(AssetError, match=r"no triangles"):
        import_mesh(source, "crate", mass=0.2)


def test_unreadable_imported_object_says_how_to_fix_it(tmp_path: Path) -> None:
    result = import_mesh(_write(_box(), tmp_path / "crate.stl"), "crate", mass=0.2)
    (result.object_dir / "mesh.npz").write_bytes(b"PK broken")
    with pytest.raises(AssetError, match=r"mesh.npz is unreadable.*import the mesh again"):
        load_imported("crate")
    (result.object_dir / "object.json").write_text("{")
    with pytest.raises(AssetError, match=r"object.json is unreadable.*import the mesh again"):
        load_imported("crate")
    assert [info.name for info in list_objects()] == ["box", "bottle", "banana"]
