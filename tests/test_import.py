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
from hoic.assets.decompose import entry_dir, mesh_hash
from hoic.assets.importer import MeshRepair, import_mesh, load_imported
from hoic.assets.meshes import banana_mesh
from hoic.assets.objects import box_inertia
from hoic.cli import main
from hoic.config import DecompositionConfig
from hoic.errors import AssetError
from hoic.paths import imported_object_names, imported_objects_dir
from synthetic_scans import make_scan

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


FAST = DecompositionConfig(
    threshold=0.3, max_convex_hull=4, mcts_iterations=20, preprocess_resolution=30
)
"""A cheap decomposition for the scan tests: their subject is the repair, not the parts."""

SCAN_SHAPES = {
    "box": lambda: trimesh.creation.box(extents=SIZE).subdivide().subdivide(),
    "cylinder": lambda: trimesh.creation.cylinder(radius=0.03, height=0.08, sections=24),
    "capsule": lambda: trimesh.creation.capsule(height=0.06, radius=0.02, count=[12, 12]),
}


def _edge_uses(mesh: trimesh.Trimesh) -> np.ndarray:
    return np.bincount(trimesh.grouping.unique_rows(mesh.edges_sorted)[1])


@pytest.mark.parametrize("shape", list(SCAN_SHAPES))
def test_a_scan_imports_without_its_stray_fragments(tmp_path: Path, shape: str) -> None:
    scan = make_scan(SCAN_SHAPES[shape](), seed=3)
    uses = _edge_uses(scan.mesh)
    assert (uses > 2).sum() >= 6 and (uses == 1).any()  # fins, loose pieces, holes: refused before
    source = _write(scan.mesh, tmp_path / f"{shape}_scan.ply")
    result = import_mesh(source, "scan", mass=0.1, config=FAST)

    assert result.repair == MeshRepair(
        components=1 + scan.fragments,
        dropped_components=scan.fragments,
        dropped_faces=scan.fragment_faces,
    )
    record = json.loads((result.object_dir / "object.json").read_text())
    assert record["dropped_fragments"] == {
        "components": scan.fragments,
        "faces": scan.fragment_faces,
    }
    # what is left is the noisy solid: its faces (the holes closed), volume and extents
    repaired = trimesh.Trimesh(result.asset.visual_vertices, result.asset.visual_faces)
    assert repaired.is_watertight and repaired.body_count == 1
    assert len(repaired.faces) == len(scan.body.faces)
    assert repaired.volume == pytest.approx(scan.body.volume, rel=1e-6)
    np.testing.assert_allclose(result.asset.extents, scan.body.extents, atol=1e-9)
    assert record["volume"] == pytest.approx(scan.body.volume, rel=1e-6)
    assert load_object("scan").mass == 0.1


def test_a_clean_mesh_is_not_changed_by_the_repair(tmp_path: Path) -> None:
    mesh = banana_mesh(rings=16, ring_points=12)
    result = import_mesh(_write(mesh, tmp_path / "fruit.ply"), "fruit", mass=0.1)
    assert result.repair == MeshRepair(components=1)
    record = json.loads((result.object_dir / "object.json").read_text())
    assert "dropped_fragments" not in record
    assert set(record) == {
        "format", "name", "mass", "units", "scale", "source_file", "source_sha256",
        "mesh_hash", "extents", "volume", "com", "inertia", "decomposition_key",
        "decomposition_parameters", "part_count",
    }  # fmt: skip
    centred = mesh.vertices - mesh.bounds.mean(axis=0)
    # the same vertices and faces in the same order: the same hash, so the same convex parts
    np.testing.assert_array_equal(result.asset.visual_faces, mesh.faces)
    np.testing.assert_allclose(result.asset.visual_vertices, centred, atol=1e-12)
    assert record["mesh_hash"] == mesh_hash(result.asset.visual_vertices, mesh.faces)


def test_a_small_closed_body_is_a_part_not_a_fragment(tmp_path: Path) -> None:
    cap = trimesh.creation.box(extents=(0.01, 0.01, 0.01))  # 12 faces, 1.6 % of the body's
    cap.apply_translation([0.0, 0.0, 0.045])
    body = trimesh.creation.box(extents=SIZE).subdivide().subdivide().subdivide()  # 768 faces
    source = _write(trimesh.util.concatenate([body, cap]), tmp_path / "capped.stl")
    result = import_mesh(source, "capped", mass=0.2, config=FAST)
    assert result.repair == MeshRepair(components=2)
    assert len(result.asset.visual_faces) == 768 + 12
    np.testing.assert_allclose(result.asset.extents, (0.04, 0.06, 0.09), atol=1e-9)


def test_a_scan_with_a_hole_too_large_to_fill_is_refused(tmp_path: Path) -> None:
    clean = SCAN_SHAPES["capsule"]()
    # a vertex's whole fan removed from the solid: a hole of 6 or more edges, which trimesh's
    # hole filling (triangles and quads) leaves open
    fan = np.flatnonzero((clean.faces == 100).any(axis=1))
    scan = make_scan(clean, seed=5, holes=0)
    broken = trimesh.Trimesh(scan.mesh.vertices, np.delete(scan.mesh.faces, fan, axis=0))
    source = _write(broken, tmp_path / "torn_scan.ply")
    with pytest.raises(AssetError) as info:
        import_mesh(source, "torn", mass=0.1, config=FAST)
    message = str(info.value)
    assert message.startswith("torn_scan.ply: the mesh is not watertight after repair: ")
    assert f"{len(fan)} open boundary edges (holes) in its largest component" in message
    dropped = f"{scan.fragments} stray fragments ({scan.fragment_faces} faces)"
    assert f"the repair dropped {dropped} but cannot close the rest" in message
    assert "Fix: close the mesh in a modelling tool" in message
    assert imported_object_names() == []


def test_a_large_open_piece_is_not_dropped_as_a_fragment(tmp_path: Path) -> None:
    body = trimesh.creation.box(extents=SIZE).subdivide().subdivide()  # 192 faces
    sheet = trimesh.creation.box(extents=(0.02, 0.02, 0.02)).subdivide()  # 48 faces, 25 %
    sheet.update_faces(sheet.face_normals[:, 2] < 0.9)  # open at the top: 40 faces
    sheet.remove_unreferenced_vertices()
    sheet.apply_translation([0.0, 0.0, 0.06])
    source = _write(trimesh.util.concatenate([body, sheet]), tmp_path / "handle.ply")
    with pytest.raises(AssetError) as info:
        import_mesh(source, "handle", mass=0.1, config=FAST)
    message = str(info.value)
    assert "not watertight after repair: 8 open boundary edges (holes)" in message
    assert "in a component of 40 faces, too large for a stray fragment" in message
    assert "5% of the largest component's 192" in message


def test_scan_units_are_still_detected(tmp_path: Path) -> None:
    scan = make_scan(SCAN_SHAPES["cylinder"](), seed=1)
    in_mm = scan.mesh.copy()
    in_mm.apply_scale(1000.0)
    source = _write(in_mm, tmp_path / "scan_mm.ply")
    with pytest.raises(AssetError, match=r"scan_mm.ply: its largest extent is .*--units mm"):
        import_mesh(source, "scan", mass=0.1, config=FAST)
    result = import_mesh(source, "scan", mass=0.1, units="mm", config=FAST)
    assert result.repair.dropped_faces == scan.fragment_faces
    np.testing.assert_allclose(result.asset.extents, scan.body.extents, atol=1e-9)
    in_m = _write(scan.mesh, tmp_path / "scan_m.ply")
    with pytest.raises(AssetError, match=r"--units m\b"):
        import_mesh(in_m, "scan", mass=0.1, units="mm", config=FAST)


def test_assets_import_says_what_the_repair_dropped(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scan = make_scan(SCAN_SHAPES["capsule"](), seed=2, fins=7, loose=0, patches=0)
    source = _write(scan.mesh, tmp_path / "bottle_scan.ply")
    args = ["assets", "import", str(source), "--name", "bottle_scan", "--mass", "0.05"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "imported 'bottle_scan'" in out
    assert "repair: dropped 7 stray fragments (7 faces)" in out
    assert f"kept {len(scan.body.faces):,} faces" in out
