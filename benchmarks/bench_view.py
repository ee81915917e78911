"""Costs of the browser viewer: loading a sequence, scrubbing, a live session's frames; and the
same work in rerun's web viewer, the alternative docs/view.md weighs (``--rerun``).

The 600 first frames of a bundled box test sequence are shown three ways: the input, its
ground truth as a ghost, and a refinement of it (``--refined FILE``, from ``hoic refine``;
without it the input stands in). Every pose is MuJoCo's (`hoic.render.view.posing`) in both
libraries, so the numbers compare what each library adds.

- viser (hoic's viewer): ``load_s``, the viewer started and the sequences added; ``scrub_ms``,
  one frame of all three poses drawn (median); ``add_frame_us``, `LiveSession.add_frame`
  (median); ``live_draw_ms``, one live frame drawn (tracked and refined pose, contacts, arrows,
  panel; median). With ``--browser`` a headless Chromium (software WebGL) is connected while
  the drawing is timed, and ``page_s`` is the time from opening the page to a settled picture.
- rerun (``--rerun``, needs ``rerun-sdk``): ``load_s``, the recording and its servers started
  and the 600 frames of the three poses logged (meshes once, transforms per frame);
  ``live_frame_ms``, one live frame logged (two poses, contacts, arrows; median). With
  ``--browser`` its web viewer is opened and ``renders`` says whether the hand's colour shows.

    MUJOCO_GL=egl python benchmarks/bench_view.py [--refined refined.npz] [--frames 600]
        [--browser] [--rerun] [--json OUT] [--screenshots DIR]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import time
from pathlib import Path
from urllib.parse import quote

import numpy as np

CHROMIUM = "/usr/bin/chromium"
SOFTWARE_WEBGL = [
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
]


def _median_ms(samples: list[float]) -> float:
    return 1000.0 * statistics.median(samples)


def _settle(page, timeout_s: float) -> bytes:
    """Screenshots until two in a row are the same; the last one."""
    deadline = time.monotonic() + timeout_s
    last = page.screenshot()
    while time.monotonic() < deadline:
        page.wait_for_timeout(500)
        shot = page.screenshot()
        if shot == last:
            return shot
        last = shot
    return last


def _live_frames(sequence, count: int):
    from hoic.refine.control import RefinedFrame
    from hoic.scene import frame_state

    extras = sequence.extras
    zero = np.zeros((sequence.num_frames, 3))

    def wrench(force: str, torque: str, t: int) -> np.ndarray:
        return np.concatenate([extras.get(force, zero)[t], extras.get(torque, zero)[t]])

    return [
        RefinedFrame(
            index=t,
            state=frame_state(sequence, t),
            compensation=wrench("compensation_force", "compensation_torque", t),
            residual=wrench("residual_force", "residual_torque", t),
            contact=wrench("contact_force", "contact_torque", t),
            num_contacts=int(extras["num_contacts"][t]) if "num_contacts" in extras else 0,
            reset=False,
        )
        for t in range(count)
    ]


def bench_viser(inputs, truth, refined, browser, shots: Path | None) -> dict[str, float]:
    from hoic.render.view import Viewer

    result: dict[str, float] = {}
    start = time.perf_counter()
    viewer = Viewer(port=0)
    viewer.add_sequence("input", inputs, truth=truth)
    viewer.add_sequence("refined", refined)
    result["load_s"] = time.perf_counter() - start
    page = None
    if browser is not None:
        page = browser.new_page(viewport={"width": 960, "height": 640})
        start = time.perf_counter()
        page.goto(viewer.url)
        shot = _settle(page, 60.0)
        result["page_s"] = time.perf_counter() - start
        if shots:
            (shots / "viser.png").write_bytes(shot)
    samples = []
    for t in range(1, 101):
        tic = time.perf_counter()
        viewer.show_frame(t)
        samples.append(time.perf_counter() - tic)
    result["scrub_ms"] = _median_ms(samples)
    frames = _live_frames(refined, 300)
    session = viewer.live_session("bench", refined.object, refined.hand_scale)
    adds, draws = [], []
    for frame in frames:
        tic = time.perf_counter()
        session.add_frame(frame.index, frame.state, frame)
        adds.append(time.perf_counter() - tic)
    for _ in range(100):
        tic = time.perf_counter()
        session._draw(force=True)  # what the viewer's drawing thread does per frame
        draws.append(time.perf_counter() - tic)
    result["add_frame_us"] = 1000.0 * _median_ms(adds)
    result["live_draw_ms"] = _median_ms(draws)
    if page is not None:
        page.close()
    viewer.close()
    return result


def bench_rerun(inputs, truth, refined, browser, shots: Path | None) -> dict[str, float]:
    import rerun as rr

    from hoic.render.palette import ROLE_COLOURS, Role, role_of
    from hoic.render.view.posing import PosedScene
    from hoic.scene import frame_state

    result: dict[str, float] = {}
    poses = {"input": (inputs, role_of(inputs)), "truth": (truth, Role.TRUTH)}
    poses["refined"] = (refined, role_of(refined))
    scenes = {name: PosedScene(s.object, s.hand_scale) for name, (s, _) in poses.items()}
    start = time.perf_counter()
    rr.init("hoic_bench", spawn=False)
    uri = rr.serve_grpc()
    rr.serve_web_viewer(connect_to=uri, open_browser=False)
    for name, (_, role) in poses.items():
        colours = ROLE_COLOURS[role]
        for mesh in scenes[name].meshes:
            rr.log(
                f"{name}/{mesh.name}",
                rr.Mesh3D(
                    vertex_positions=mesh.vertices,
                    triangle_indices=mesh.faces,
                    albedo_factor=[*colours.rgb255(mesh.part), round(255 * colours.opacity)],
                ),
                static=True,
            )
    for t in range(inputs.num_frames):
        rr.set_time("frame", sequence=t)
        for name, (sequence, _) in poses.items():
            pose = scenes[name].pose(frame_state(sequence, t))
            for mesh, position, quat in zip(
                scenes[name].meshes, pose.positions, pose.quats, strict=True
            ):
                xyzw = [quat[1], quat[2], quat[3], quat[0]]
                rr.log(
                    f"{name}/{mesh.name}",
                    rr.Transform3D(translation=position, quaternion=rr.Quaternion(xyzw=xyzw)),
                )
    rr.get_data_recording().flush()
    result["load_s"] = time.perf_counter() - start
    samples = []
    for t in range(300):
        tic = time.perf_counter()
        rr.set_time("live", sequence=t)
        for name in ("input", "refined"):
            sequence = poses[name][0]
            pose = scenes[name].pose(frame_state(sequence, t))
            for mesh, position, quat in zip(
                scenes[name].meshes, pose.positions, pose.quats, strict=True
            ):
                xyzw = [quat[1], quat[2], quat[3], quat[0]]
                rr.log(
                    f"live/{name}/{mesh.name}",
                    rr.Transform3D(translation=position, quaternion=rr.Quaternion(xyzw=xyzw)),
                )
            rr.log(f"live/{name}/contacts", rr.Points3D(pose.contacts, radii=0.003))
            rr.log(
                f"live/{name}/forces",
                rr.Arrows3D(origins=[pose.object_com], vectors=[[0.0, 0.0, 0.1]]),
            )
        samples.append(time.perf_counter() - tic)
    result["live_frame_ms"] = _median_ms(samples)
    if browser is not None:
        page = browser.new_page(viewport={"width": 960, "height": 640})
        start = time.perf_counter()
        page.goto(f"http://127.0.0.1:9090/?url={quote(uri, safe='')}")
        shot = _settle(page, 90.0)
        result["page_s"] = time.perf_counter() - start
        if shots:
            (shots / "rerun.png").write_bytes(shot)
        import io

        from PIL import Image

        image = np.asarray(Image.open(io.BytesIO(shot)).convert("RGB")).astype(int)
        hand = np.array(ROLE_COLOURS[Role.INPUT].rgb255("hand"))
        result["renders"] = float((np.abs(image - hand).max(-1) < 60).sum() > 500)
        page.close()
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--refined", type=Path, help="a refinement of box test sequence 0")
    parser.add_argument("--frames", type=int, default=600, help="frames shown")
    parser.add_argument("--browser", action="store_true", help="connect headless Chromium")
    parser.add_argument("--rerun", action="store_true", help="also measure rerun-sdk")
    parser.add_argument("--screenshots", type=Path, help="write the pages' pictures here")
    parser.add_argument("--json", help="also write the results to this JSON file")
    args = parser.parse_args()

    os.environ.setdefault("MUJOCO_GL", "egl")
    from hoic.data import load_sequence
    from hoic.data.bundled import bundled_sequences
    from hoic.evaluate.metrics import ground_truth_of

    source = load_sequence(bundled_sequences("box")[0]).slice_frames(0, args.frames)
    truth = ground_truth_of(source)
    inputs = dataclasses.replace(source, gt={})
    refined = inputs
    if args.refined:
        refined = load_sequence(args.refined).slice_frames(0, args.frames)
    if args.screenshots:
        args.screenshots.mkdir(parents=True, exist_ok=True)

    results: dict[str, dict[str, float]] = {}
    playwright = browser = None
    if args.browser:
        from playwright.sync_api import sync_playwright

        playwright = sync_playwright().start()
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=SOFTWARE_WEBGL)
    try:
        results["viser"] = bench_viser(inputs, truth, refined, browser, args.screenshots)
        if args.rerun:
            results["rerun"] = bench_rerun(inputs, truth, refined, browser, args.screenshots)
    finally:
        if browser is not None:
            browser.close()
            playwright.stop()
    print(f"box test sequence 0, {args.frames} frames, browser: {'yes' if args.browser else 'no'}")
    for library, numbers in results.items():
        print(library + ": " + ", ".join(f"{k} {v:.3g}" for k, v in numbers.items()))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as file:
            json.dump(results, file, indent=2)


if __name__ == "__main__":
    main()
