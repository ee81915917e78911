"""Comparison videos and still strips of sequences of one object, rendered offscreen.

Each input is a `hoic.sequence/1` sequence (a kinematic input, a refined output, a baseline),
drawn on a scene of its own object, hand scale and tracker camera (`sequence_scene`). Two layouts:

- side by side: one panel per sequence (and per view), each labelled with its name, the frame
  number and the time;
- ghost: the other sequences drawn over the first one, semi-transparent and tinted. Their hand and
  object geoms are appended to the first scene's geom list (`SceneRenderer` ghosts) and everything
  is drawn in one pass, so a frame costs one render whatever the number of sequences and depth is
  right: a ghost behind the first hand is hidden by it, one in front is blended over it. Rendering
  each sequence alone and alpha-blending the images would cost one render per sequence, fade the
  first sequence wherever a ghost shows background, and get occlusions wrong.

Videos are H.264 mp4 files written through imageio-ffmpeg (the ``video`` extra:
``pip install 'hoic[video]'``); strips are PNG files (no extra needed).
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import logging
import math
import os
from collections.abc import Sequence as SequenceOf
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw, ImageFont
from scipy.ndimage import uniform_filter1d

from hoic.config import HandConfig, SceneConfig
from hoic.data.io import load_sequence
from hoic.data.sequence import Sequence
from hoic.errors import ConfigError, RenderError, SequenceError
from hoic.io_utils import atomic_path
from hoic.render.offscreen import Ghost, SceneRenderer, orbit_camera, save_png, scene_with_camera
from hoic.render.palette import ROLE_COLOURS, Role, paint, role_of
from hoic.rotations import quat_to_matrix
from hoic.scene import Scene, build_scene, frame_state, set_state
from hoic.scene.build import camera_intrinsics

logger = logging.getLogger(__name__)

SequenceSource = Sequence | str | os.PathLike
"""A sequence, or the path of a `hoic.sequence/1` file."""

GHOST_COLOURS: tuple[tuple[float, float, float], ...] = (
    (0.95, 0.25, 0.2),
    (0.2, 0.8, 0.3),
    (0.7, 0.3, 0.95),
    (1.0, 0.6, 0.1),
)
"""Tints (RGB, 0–1) of the compared sequences in the ghost layout, in order (repeated)."""

VIDEO_PRESET = "veryfast"
"""x264 preset: cheaper than the default ("medium"), which matters because the encoder shares the
CPU with the renderer, at a similar file size on these mostly still scenes."""

_TEXT_RGB = (255, 255, 255)
_TEXT_BACKGROUND = (24, 24, 24)
_TEXT_PAD = 3


class View(enum.Enum):
    """Which cameras the panels show.

    Attributes:
        CAMERA: The sequence's tracker camera.
        SIDE: An orbit camera beside the scene, looking at the object.
        GRASP: A camera beside the grasp that follows the hand: it looks at the midpoint of
            palm and object from the palm's side and below its grasping side
            (`GRASP_DIRECTION_PALM`), where the fingers' contacts with the object are seen in
            profile; its direction is smoothed over `RenderConfig.grasp_smoothing`.
        BOTH: `CAMERA` and `SIDE`, one row of panels each.
    """

    CAMERA = "camera"
    SIDE = "side"
    GRASP = "grasp"
    BOTH = "both"


GRASP_DIRECTION_PALM = np.array([-1.0, 0.0, -0.6]) / math.hypot(1.0, 0.6)
"""Where the `View.GRASP` camera stands, as a unit direction from its target in the palm frame
(fingers along +y, the grasping side facing −z): beside the palm, 31° below it."""


class Layout(enum.Enum):
    """How several sequences share a frame.

    Attributes:
        SIDE_BY_SIDE: One panel per sequence.
        GHOST: One panel; the other sequences drawn over the first, semi-transparent.
    """

    SIDE_BY_SIDE = "side-by-side"
    GHOST = "ghost"


@dataclass(frozen=True)
class RenderConfig:
    """Settings of comparison videos and strips.

    Attributes:
        width: Width of one panel (px); even for videos (H.264 in yuv420p).
        height: Height of one panel (px); even for videos.
        view: Which cameras the panels show: a view, or several, one row of panels each.
        layout: How several sequences share a frame.
        fps: Frame rate of the video (Hz); one video frame per sequence frame.
        annotate: Whether panels carry their labels, frame number and time.
        ghost_alpha: Opacity of the ghosts (0–1].
        side_distance: Distance of the side camera from the object (m).
        side_azimuth: Azimuth of the side camera (degrees, MuJoCo's convention: 90 looks along
            world +y like the tracker camera).
        side_elevation: Elevation of the side camera (degrees, < 0 looks down).
        grasp_distance: Distance of the grasp camera from its target (m).
        grasp_smoothing: Time over which the grasp camera's direction and target are averaged
            (s), so that it follows the hand without its jitter.
    """

    width: int = 640
    height: int = 480
    view: View | tuple[View, ...] = View.CAMERA
    layout: Layout = Layout.SIDE_BY_SIDE
    fps: float = 30.0
    annotate: bool = True
    ghost_alpha: float = 0.45
    side_distance: float = 0.6
    side_azimuth: float = 145.0
    side_elevation: float = -20.0
    grasp_distance: float = 0.35
    grasp_smoothing: float = 1.0

    def __post_init__(self) -> None:
        views = self.view if isinstance(self.view, tuple) else (self.view,)
        checks = {
            "width": (self.width >= 16, "use at least 16 px"),
            "height": (self.height >= 16, "use at least 16 px"),
            "view": (
                bool(views) and all(isinstance(v, View) for v in views),
                "use a hoic.render.video.View member or a tuple of them",
            ),
            "layout": (isinstance(self.layout, Layout), "use a hoic.render.video.Layout member"),
            "fps": (math.isfinite(self.fps) and self.fps > 0.0, "use a positive frame rate"),
            "ghost_alpha": (0.0 < self.ghost_alpha <= 1.0, "use an opacity in (0, 1]"),
            "side_distance": (self.side_distance > 0.0, "use a positive distance in m"),
            "grasp_distance": (self.grasp_distance > 0.0, "use a positive distance in m"),
            "grasp_smoothing": (self.grasp_smoothing >= 0.0, "use a time ≥ 0 in s"),
        }
        for name, (ok, fix) in checks.items():
            if not ok:
                raise ConfigError(f"RenderConfig.{name} = {getattr(self, name)!r}; {fix}")

    @property
    def views(self) -> tuple[View, ...]:
        """The views drawn, one row of panels each (`BOTH` counts as `CAMERA`, `SIDE`)."""
        views = self.view if isinstance(self.view, tuple) else (self.view,)
        return tuple(v for view in views for v in _BOTH.get(view, (view,)))


_BOTH = {View.BOTH: (View.CAMERA, View.SIDE)}

COMPARE_VIDEO = RenderConfig(width=480, height=360, view=(View.GRASP, View.CAMERA))
"""The settings of an evaluation's ``compare.mp4``: the grasp camera, where the fingers'
contacts are seen, above the tracker camera, at 480 × 360 px a panel."""


def grasp_track(
    sequence: Sequence, frames: range, config: RenderConfig
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Where the `View.GRASP` camera looks from, per frame of `frames` of a sequence.

    Returns:
        The target (len(frames), 3), m, world: the midpoint of palm and object origins; the
        azimuth and elevation (len(frames),), degrees, MuJoCo's free-camera convention, of a
        camera that stands along `GRASP_DIRECTION_PALM` turned by the palm's orientation. Both
        are averaged over `RenderConfig.grasp_smoothing` (edges: the nearest frame repeated).
    """
    span = slice(frames.start, frames.stop)
    rotation = quat_to_matrix(sequence.hand_root_quat[span])
    direction = rotation @ GRASP_DIRECTION_PALM
    target = 0.5 * (sequence.hand_root_pos[span] + sequence.obj_pos[span])
    window = max(1, round(config.grasp_smoothing * sequence.fps))
    direction = uniform_filter1d(direction, window, axis=0, mode="nearest")
    target = uniform_filter1d(target, window, axis=0, mode="nearest")
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    # The camera looks along −direction; elevations near ±90° would spin the free camera.
    azimuth = np.degrees(np.arctan2(-direction[:, 1], -direction[:, 0]))
    elevation = np.clip(np.degrees(np.arcsin(np.clip(-direction[:, 2], -1, 1))), -80, 80)
    return target, azimuth, elevation


def parse_frame_range(text: str) -> tuple[int, int]:
    """Parses ``"a:b"`` (frames a to b − 1) into ``(a, b)``.

    Raises:
        ConfigError: If the text is not two integers 0 ≤ a < b separated by a colon.
    """
    start, colon, stop = text.partition(":")
    try:
        frames = (int(start), int(stop))
    except ValueError:
        frames = None
    if not colon or frames is None or not 0 <= frames[0] < frames[1]:
        raise ConfigError(
            f"frames = {text!r} is not a frame range; write a:b with integers 0 ≤ a < b "
            "(frames a to b − 1, e.g. 0:90)"
        )
    return frames


def _scaled_intrinsics(
    intrinsics: NDArray[np.float64], size: tuple[int, int], width: int, height: int
) -> NDArray[np.float64]:
    """The intrinsics (3, 3) of a camera of image `size` (width, height) resampled to
    `width` × `height` px."""
    return np.diag([width / size[0], height / size[1], 1.0]) @ intrinsics


def sequence_scene(sequence: Sequence, width: int = 640, height: int = 480) -> Scene:
    """Builds the scene a sequence is drawn in: its object, a hand of its `hand_scale`, and its
    tracker camera at `width` × `height` px.

    The camera is the file's (`camera_K`, `camera_T_cw`, `image_size`) when it has one, else the
    default `CameraConfig`; its intrinsics are scaled from its image size to `width` × `height`.

    Raises:
        AssetError: If the object is unknown.
        SequenceError: If the file's camera is not a pinhole camera at a rigid pose.
    """
    config = SceneConfig(hand=HandConfig(scale=sequence.hand_scale))
    default = config.camera
    size = (default.width, default.height)
    if sequence.camera_K is None or sequence.camera_T_cw is None:
        intrinsics = _scaled_intrinsics(camera_intrinsics(default), size, width, height)
        (fx, _, cx), (_, fy, cy) = intrinsics[:2]
        camera = dataclasses.replace(
            default,
            width=width,
            height=height,
            fx=float(fx),
            fy=float(fy),
            cx=float(cx),
            cy=float(cy),
        )
        return build_scene(sequence.object, dataclasses.replace(config, camera=camera))
    if sequence.image_size is not None:
        size = (int(sequence.image_size[0]), int(sequence.image_size[1]))
    intrinsics = _scaled_intrinsics(sequence.camera_K, size, width, height)
    return scene_with_camera(
        sequence.object, intrinsics, sequence.camera_T_cw, (width, height), config
    )


@dataclass(frozen=True)
class _Input:
    """One sequence to draw, how panels label it, and how errors name it."""

    sequence: Sequence
    label: str
    name: str


def _inputs(sources: SequenceOf[SequenceSource], labels: SequenceOf[str] | None) -> list[_Input]:
    if not sources:
        raise ConfigError("sequences is empty; pass at least one sequence or file")
    if labels is not None and len(labels) != len(sources):
        raise ConfigError(
            f"labels has {len(labels)} entries for {len(sources)} sequences; give one label "
            "per sequence, or none to use the file names"
        )
    inputs = []
    for k, source in enumerate(sources):
        if isinstance(source, Sequence):
            sequence, default = source, f"sequence {k}"
        else:
            sequence, default = load_sequence(source), Path(source).stem
        label = default if labels is None else labels[k]
        name = default if isinstance(source, Sequence) else str(source)
        inputs.append(_Input(sequence, label, name))
    return inputs


def _frame_range(inputs: list[_Input], frames: tuple[int, int] | None) -> range:
    """Checks that the inputs can share frames and returns the frames to draw."""
    first = inputs[0]
    for item in inputs[1:]:
        if item.sequence.object != first.sequence.object:
            raise SequenceError(
                "object",
                f"{item.name} is of {item.sequence.object!r} but {first.name} is of "
                f"{first.sequence.object!r}",
                "compare sequences of one object",
            )
        if not math.isclose(item.sequence.fps, first.sequence.fps):
            raise SequenceError(
                "fps",
                f"{item.name} runs at {item.sequence.fps:g} Hz but {first.name} at "
                f"{first.sequence.fps:g} Hz",
                "compare sequences of one frame rate",
            )
    shortest = min(inputs, key=lambda item: item.sequence.num_frames)
    length = shortest.sequence.num_frames
    if frames is None:
        longest = max(inputs, key=lambda item: item.sequence.num_frames)
        if longest.sequence.num_frames != length:
            raise SequenceError(
                "frames",
                f"{shortest.name} has {length} frames but {longest.name} has "
                f"{longest.sequence.num_frames}",
                f"select a common range, e.g. frames=(0, {length}) (hoic render --frames "
                f"0:{length})",
            )
        return range(length)
    start, stop = frames
    if not 0 <= start < stop <= length:
        raise SequenceError(
            "frames",
            f"{start}:{stop} is not within the {length} frames of {shortest.name}",
            f"select a:b with 0 ≤ a < b ≤ {length}",
        )
    return range(start, stop)


def _check_truth(truth: Sequence | None, inputs: list[_Input], frames: range) -> None:
    """Checks that the truth is of the inputs' object and holds their frames."""
    if truth is None:
        return
    first = inputs[0]
    if truth.object != first.sequence.object:
        raise SequenceError(
            "object",
            f"the truth is of {truth.object!r} but {first.name} of {first.sequence.object!r}",
            "draw the truth of the rendered sequences",
        )
    if truth.num_frames < frames.stop:
        raise SequenceError(
            "frames",
            f"the truth has {truth.num_frames} frames, fewer than the {frames.stop} drawn",
            "draw the truth of the rendered sequences",
        )


@dataclass(frozen=True)
class _Panel:
    """One panel: which renderer draws it, through which camera, under which label lines."""

    renderer: SceneRenderer
    camera: mujoco.MjvCamera | None
    lines: tuple[tuple[str, tuple[int, int, int]], ...]


def _rgb255(rgb: tuple[float, float, float]) -> tuple[int, int, int]:
    red, green, blue = (round(255 * c) for c in rgb)
    return red, green, blue


class _Compositor:
    """Poses every scene at a frame and draws the panels of that frame.

    The panels form a grid of `rows` (one per view) × `columns` (one per sequence side by side,
    one in the ghost layout). Each sequence is drawn in its role's colours
    (`hoic.render.palette`), the truth, when given, as a translucent ghost in every panel.
    Scenes and renderers are made once; `close()` releases them.
    """

    def __init__(
        self, inputs: list[_Input], config: RenderConfig, frames: range, truth: Sequence | None
    ) -> None:
        self._inputs = inputs
        self._config = config
        self._frames = frames
        self._truth = truth
        self._font = ImageFont.load_default()
        self._scenes = [sequence_scene(i.sequence, config.width, config.height) for i in inputs]
        for item, scene in zip(inputs, self._scenes, strict=True):
            paint(scene, role_of(item.sequence))
        truth_ghosts: list[Ghost] = []
        truth_legend: list[tuple[str, tuple[int, int, int]]] = []
        if truth is not None:
            self._truth_scene = sequence_scene(truth, config.width, config.height)
            paint(self._truth_scene, Role.TRUTH)
            truth_ghosts = [Ghost(self._truth_scene, None)]
            truth_legend = [("truth (ghost)", ROLE_COLOURS[Role.TRUTH].rgb255("hand"))]
        self._stack = contextlib.ExitStack()
        first = inputs[0].sequence
        target = first.obj_pos[frames.start : frames.stop].mean(axis=0)
        side = orbit_camera(
            target, config.side_distance, config.side_azimuth, config.side_elevation
        )
        self._grasp = orbit_camera(target, config.grasp_distance, 0.0, 0.0)
        self._grasp_track = grasp_track(first, frames, config)
        cameras = {View.CAMERA: None, View.SIDE: side, View.GRASP: self._grasp}
        views = config.views

        def titled(item: _Input, view: View) -> tuple[str, tuple[int, int, int]]:
            text = f"{item.label} ({view.value})" if len(views) > 1 else item.label
            return text, ROLE_COLOURS[role_of(item.sequence)].rgb255("hand")

        self.panels: list[_Panel] = []
        try:
            if config.layout is Layout.GHOST:
                colours = [GHOST_COLOURS[k % len(GHOST_COLOURS)] for k in range(len(inputs) - 1)]
                ghosts = [
                    Ghost(scene, (*colour, config.ghost_alpha))
                    for scene, colour in zip(self._scenes[1:], colours, strict=True)
                ]
                renderer = self._stack.enter_context(
                    SceneRenderer(self._scenes[0], [*ghosts, *truth_ghosts])
                )
                legend = [(i.label, _rgb255(c)) for i, c in zip(inputs[1:], colours, strict=True)]
                for view in views:
                    lines = (titled(inputs[0], view), *legend, *truth_legend)
                    self.panels.append(_Panel(renderer, cameras[view], lines))
            else:
                renderers = [
                    self._stack.enter_context(SceneRenderer(s, truth_ghosts)) for s in self._scenes
                ]
                for view in views:
                    for item, renderer in zip(inputs, renderers, strict=True):
                        lines = (titled(item, view), *truth_legend)
                        self.panels.append(_Panel(renderer, cameras[view], lines))
        except BaseException:
            self._stack.close()
            raise
        self.rows = len(views)
        self.columns = len(self.panels) // self.rows

    def pose(self, t: int) -> None:
        """Puts every scene in frame `t` of its sequence, and the grasp camera at its place."""
        for item, scene in zip(self._inputs, self._scenes, strict=True):
            set_state(scene, frame_state(item.sequence, t))
        if self._truth is not None:
            set_state(self._truth_scene, frame_state(self._truth, t))
        target, azimuth, elevation = self._grasp_track
        k = t - self._frames.start
        self._grasp.lookat[:] = target[k]
        self._grasp.azimuth, self._grasp.elevation = azimuth[k], elevation[k]

    def draw(self, panel: _Panel, t: int, out: NDArray[np.uint8]) -> None:
        """Renders `panel` (posed at frame `t`) into `out`, (height, width, 3) RGB."""
        panel.renderer.render(panel.camera, out=out)
        if self._config.annotate:
            time_s = t / self._inputs[0].sequence.fps
            lines = (*panel.lines, (f"frame {t}  {time_s:.2f} s", _TEXT_RGB))
            _write_text(out, lines, self._font)

    def close(self) -> None:
        """Releases the renderers."""
        self._stack.close()

    def __enter__(self) -> _Compositor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _write_text(
    image: NDArray[np.uint8], lines: SequenceOf[tuple[str, tuple[int, int, int]]], font: Any
) -> None:
    """Writes lines of coloured text (RGB 0–255) on a dark box in the image's top-left corner.

    Only the box is drawn with Pillow and copied in, not the whole image.
    """
    line_height = font.getbbox("Ag")[3] + 2
    width = max(math.ceil(font.getlength(text)) for text, _ in lines) + 2 * _TEXT_PAD
    height = line_height * len(lines) + 2 * _TEXT_PAD
    box = Image.new("RGB", (width, height), _TEXT_BACKGROUND)
    draw = ImageDraw.Draw(box)
    for k, (text, colour) in enumerate(lines):
        draw.text((_TEXT_PAD, _TEXT_PAD + k * line_height), text, fill=colour, font=font)
    rows, columns = min(height, image.shape[0]), min(width, image.shape[1])
    image[:rows, :columns] = np.asarray(box)[:rows, :columns]


def _panel_views(
    canvas: NDArray[np.uint8], cells: SequenceOf[tuple[int, int]], height: int, width: int
) -> list[NDArray[np.uint8]]:
    """Views of the canvas, one per (row, column) cell of height × width px."""
    return [canvas[r * height : (r + 1) * height, c * width : (c + 1) * width] for r, c in cells]


def _video_writer(path: Path, width: int, height: int, fps: float) -> Any:
    """Starts an H.264 encoder (an ffmpeg process) that takes (height, width, 3) RGB frames."""
    try:
        import imageio_ffmpeg
    except ImportError:
        raise RenderError(
            "writing mp4 needs imageio-ffmpeg; install it with pip install 'hoic[video]'"
        ) from None
    writer = imageio_ffmpeg.write_frames(
        str(path),
        (width, height),
        fps=fps,
        codec="libx264",
        macro_block_size=2,
        ffmpeg_log_level="error",
        output_params=["-preset", VIDEO_PRESET],
    )
    try:
        writer.send(None)  # starts ffmpeg
    except RuntimeError as err:  # imageio-ffmpeg finds no ffmpeg executable
        raise RenderError(
            f"cannot start ffmpeg ({err}); reinstall imageio-ffmpeg, which ships one, or set "
            "IMAGEIO_FFMPEG_EXE to an ffmpeg with libx264"
        ) from None
    return writer


def render_comparison(
    sequences: SequenceOf[SequenceSource],
    out: str | os.PathLike[str],
    labels: SequenceOf[str] | None = None,
    frames: tuple[int, int] | None = None,
    config: RenderConfig | None = None,
    progress: bool = False,
    truth: Sequence | None = None,
) -> Path:
    """Renders sequences of one object into an H.264 mp4 video, written atomically.

    Args:
        sequences: Sequences or `hoic.sequence/1` files; the first is the reference (drawn
            solid in the ghost layout, and the side camera looks at its object).
        out: The ``.mp4`` file to write.
        labels: One label per sequence; the file names (stems) when None.
        frames: Frames ``(a, b)``: a to b − 1; all when None, which needs sequences of one
            length.
        config: Panel size, views, layout; `RenderConfig()` when None.
        progress: Whether to show a progress bar.
        truth: The ground truth (a sequence whose pose fields are the truth, e.g.
            `hoic.evaluate.metrics.ground_truth_of(input)`), drawn as a translucent ghost in
            every panel; none when None.

    Returns:
        The path written. The video has b − a frames of (rows · height) × (columns · width)
        px: one row per view, one column per sequence side by side (one in the ghost layout).

    Raises:
        ConfigError: If the panel size is odd, or labels do not match the sequences.
        SequenceError: If a file cannot be read, the sequences (or the truth) are of different
            objects or frame rates, or the frames are not common to all of them.
        RenderError: If no OpenGL context can be made or imageio-ffmpeg is missing.
    """
    from tqdm import tqdm

    config = config or RenderConfig()
    if config.width % 2 or config.height % 2:
        raise ConfigError(
            f"panel size {config.width} × {config.height} px: H.264 (yuv420p) needs an even "
            "width and height; choose even sizes"
        )
    inputs = _inputs(sequences, labels)
    span = _frame_range(inputs, frames)
    _check_truth(truth, inputs, span)
    with _Compositor(inputs, config, span, truth) as compositor, atomic_path(out) as tmp:
        height, width = config.height, config.width
        rows, columns = compositor.rows, compositor.columns
        canvas = np.zeros((rows * height, columns * width, 3), dtype=np.uint8)
        cells = [divmod(k, columns) for k in range(len(compositor.panels))]
        views = _panel_views(canvas, cells, height, width)
        writer = _video_writer(tmp, columns * width, rows * height, config.fps)
        try:
            for t in tqdm(span, disable=not progress, unit="frame", desc="rendering"):
                compositor.pose(t)
                for panel, view in zip(compositor.panels, views, strict=True):
                    compositor.draw(panel, t, view)
                writer.send(canvas)
        finally:
            writer.close()
    logger.info("wrote %s (%d frames)", out, len(span))
    return Path(out)


def strip_frames(frames: range, count: int) -> list[int]:
    """The frames a strip shows: `count` frames spread evenly from the first to the last of
    `frames` (all of them when there are fewer)."""
    if count >= len(frames):
        return list(frames)
    picks = np.linspace(frames.start, frames.stop - 1, count).round().astype(int)
    return [int(t) for t in picks]


def render_strip(
    sequences: SequenceOf[SequenceSource],
    out: str | os.PathLike[str],
    labels: SequenceOf[str] | None = None,
    frames: tuple[int, int] | None = None,
    count: int = 5,
    config: RenderConfig | None = None,
    truth: Sequence | None = None,
) -> Path:
    """Renders a still strip of sequences of one object into a PNG file, written atomically.

    Each row is one panel (a sequence and a view; in the ghost layout, a view), each column one
    frame of `strip_frames(frames, count)`.

    Args:
        sequences: Sequences or `hoic.sequence/1` files, as in `render_comparison`.
        out: The ``.png`` file to write.
        labels: One label per sequence; the file names (stems) when None.
        frames: Frames ``(a, b)``: a to b − 1; all when None, which needs sequences of one
            length.
        count: Number of frames sampled from the range (≥ 1).
        config: Panel size, views, layout; `RenderConfig()` when None (`fps` is unused).
        truth: The ground truth, drawn as a ghost in every panel, as in `render_comparison`.

    Returns:
        The path written: an image of (panels · height) × (frames · width) px.

    Raises:
        ConfigError: If `count` < 1, or labels do not match the sequences.
        SequenceError: As `render_comparison`.
        RenderError: If no OpenGL context can be made.
    """
    config = config or RenderConfig()
    if count < 1:
        raise ConfigError(f"count = {count!r}; a strip needs at least 1 frame")
    inputs = _inputs(sequences, labels)
    span = _frame_range(inputs, frames)
    _check_truth(truth, inputs, span)
    picks = strip_frames(span, count)
    with _Compositor(inputs, config, span, truth) as compositor:
        panels = compositor.panels
        strip = np.zeros((len(panels) * config.height, len(picks) * config.width, 3), np.uint8)
        for column, t in enumerate(picks):
            compositor.pose(t)
            cells = [(row, column) for row in range(len(panels))]
            views = _panel_views(strip, cells, config.height, config.width)
            for panel, view in zip(panels, views, strict=True):
                compositor.draw(panel, t, view)
    return save_png(strip, out)
