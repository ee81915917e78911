"""The browser viewer: sequences and live refinement sessions in 3-D, served by viser.

A `Viewer` runs a viser server (a Python web server; the browser draws the scene with three.js
and talks to it over a WebSocket). What it shows:

- **Sequences** (`Viewer.add_sequence`): each file's pose in its role's colours
  (`hoic.render.palette`: orange the input, blue a refinement) and its ground truth, where it has
  one, as a translucent green ghost; overlaid or side by side; one timeline (a slider, and a
  play checkbox) for all of them.
- **Live sessions** (`Viewer.live_session`): the tracked and the refined pose of each frame that
  a streaming refiner emits, with a bounded history to scrub back through.

At the shown frame, each pose also draws its hand–object contact points (the posed scene's
geometric contacts, MuJoCo's collision detection: files store no contact points) and, where
the frame has them, force arrows from the object's centre of mass: the simulated contacts'
force (`contact_force`, purple), the compensation force (`compensation_force`, red) and
torque (`compensation_torque`, dark red). The panel lists the frame's numbers: the per-frame
errors given with the sequence, the contacts, the forces, resets and lost frames.

Arrow lengths: `ARROW_PER_WEIGHT` m per the object's weight m‖g‖ for forces, and as much per
m‖g‖ · `TORQUE_ARM` for torques.

Scene nodes (viser names, for additions of one's own): ``/sequences/K`` the K-th sequence
added (its pose under ``pose/``, its truth under ``truth/``), ``/live/K_ID`` the K-th live
session opened, of id ID (``tracked/`` and ``refined/``); each geom by its MuJoCo name.

Threads: the viewer's methods may be called from any thread. `LiveSession.add_frame` only
stores the frame (a few µs); a drawing thread of the viewer draws each session's newest frame,
so a session that sends faster than the browser draws skips frames instead of falling behind.
"""

from __future__ import annotations

import contextlib
import io
import logging
import math
import threading
import time
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import viser
from numpy.typing import NDArray

from hoic.data.sequence import Sequence
from hoic.errors import ConfigError, SequenceError
from hoic.render.palette import ROLE_COLOURS, Role, role_of
from hoic.render.video import GRASP_DIRECTION_PALM
from hoic.render.view.posing import FramePose, PosedScene
from hoic.rotations import quat_to_matrix
from hoic.scene.state import HandObjectState, frame_state

if TYPE_CHECKING:
    from hoic.refine.control import RefinedFrame

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]

ARROW_PER_WEIGHT = 0.15
"""Length (m) of a force arrow of the object's weight m‖g‖."""
TORQUE_ARM = 0.05
"""A torque arrow of m‖g‖ · TORQUE_ARM (N·m) is `ARROW_PER_WEIGHT` long."""
HISTORY_FRAMES = 900
"""Frames a live session keeps for its timeline: 30 s at 30 Hz."""
SIDE_BY_SIDE_SPACING = 0.22
"""Distance (m) between the sequences of the side-by-side layout, across the initial view."""

_FORCE_RGB = {
    "contact_force": (150, 60, 220),
    "compensation_force": (230, 30, 30),
    "compensation_torque": (120, 10, 10),
}
_CONTACT_RGB = (250, 250, 40)
_CAMERA_DISTANCE = 0.45
"""Distance (m) of the initial camera from the first pose's hand and object."""
_CAMERA_FOV = math.radians(45.0)
_OVERLAID, _SIDE_BY_SIDE = "overlaid", "side by side"
_AIM_SECONDS = 2.0
"""The initial camera's direction follows the palm's mean orientation over this time (s)."""
_LIVE_DRAW_PERIOD = 1.0 / 30.0
"""Shortest time (s) between two drawings of one live session."""


class _Pose:
    """The meshes of one pose (a hand and an object) in one role's colours, with its contact
    points and force arrows, under the scene node `root`."""

    def __init__(self, server: viser.ViserServer, root: str, posed: PosedScene, role: Role):
        colours = ROLE_COLOURS[role]
        opacity = None if colours.opacity >= 1.0 else colours.opacity
        self.posed = posed
        self._weight = posed.object_mass * float(np.linalg.norm(posed.scene.model.opt.gravity))
        self._meshes = [
            server.scene.add_mesh_simple(
                f"{root}/{mesh.name}",
                mesh.vertices,
                mesh.faces,
                color=colours.rgb255(mesh.part),
                opacity=opacity,
                cast_shadow=False,
                receive_shadow=False,
                visible=False,
            )
            for mesh in posed.meshes
        ]
        self._contacts = server.scene.add_point_cloud(
            f"{root}/contacts",
            np.zeros((1, 3), dtype=np.float32),
            colors=_CONTACT_RGB,
            point_size=0.006,
            point_shape="circle",
            visible=False,
        )
        self._arrows = server.scene.add_arrows(
            f"{root}/forces",
            np.zeros((1, 2, 3), dtype=np.float32),
            colors=(0, 0, 0),
            shaft_radius=0.0015,
            head_radius=0.004,
            head_length=0.01,
            visible=False,
        )
        self.contact_count = 0
        self._shown = False

    def draw(
        self,
        pose: FramePose,
        forces: Mapping[str, FloatArray],
        show_contacts: bool,
        show_forces: bool,
    ) -> None:
        """Moves the meshes to `pose`, and draws its contacts and the given force and torque
        vectors (world frame, N and N·m, keyed as `_FORCE_RGB`) at the object's centre."""
        for handle, position, quat in zip(self._meshes, pose.positions, pose.quats, strict=True):
            handle.position = position
            handle.wxyz = quat
        if not self._shown:
            self._shown = True
            for handle in self._meshes:
                handle.visible = True
        self.contact_count = len(pose.contacts)
        if show_contacts and len(pose.contacts):
            self._contacts.points = pose.contacts.astype(np.float32)
            self._contacts.visible = True
        else:
            self._contacts.visible = False
        arrows, colours = [], []
        for key, vector in forces.items():
            unit = self._weight * (TORQUE_ARM if key.endswith("torque") else 1.0)
            tip = pose.object_com + ARROW_PER_WEIGHT * np.asarray(vector) / unit
            if np.linalg.norm(tip - pose.object_com) > 1e-4:
                arrows.append((pose.object_com, tip))
                colours.append(_FORCE_RGB[key])
        if show_forces and arrows:
            self._arrows.points = np.asarray(arrows, dtype=np.float32)
            self._arrows.colors = np.asarray(colours, dtype=np.uint8)
            self._arrows.visible = True
        else:
            self._arrows.visible = False

    def hide(self) -> None:
        """Hides the pose (its meshes, contacts and arrows)."""
        self._shown = False
        for handle in (*self._meshes, self._contacts, self._arrows):
            handle.visible = False


@dataclass
class _Entry:
    """A sequence on the shared timeline: its pose, its truth's ghost, and its numbers."""

    name: str
    sequence: Sequence
    truth: Sequence | None
    errors: dict[str, FloatArray]
    frame: Any  # the viser frame node that places the entry (side by side)
    pose: _Pose
    ghost: _Pose | None = None


def _grasp_target(hand_root_pos: FloatArray, obj_pos: FloatArray) -> FloatArray:
    """Where the camera looks: the midpoint of palm and object origins (3,), m, world."""
    return 0.5 * (np.asarray(hand_root_pos) + np.asarray(obj_pos))


def _forces_of(sequence: Sequence, t: int) -> dict[str, FloatArray]:
    return {key: sequence.extras[key][t] for key in _FORCE_RGB if key in sequence.extras}


def _number(value: float, unit: str = "", digits: int = 1) -> str:
    return "—" if not math.isfinite(value) else f"{value:.{digits}f}{unit}"


def _frame_lines(sequence: Sequence, t: int, contacts: int) -> list[str]:
    """The frame's facts that a sequence stores, as Markdown list items."""
    lines = []
    if sequence.valid is not None and not sequence.valid[t]:
        lines.append("tracker lost this frame")
    extras = sequence.extras
    if "reset" in extras and extras["reset"][t]:
        lines.append("**reset** to the input here")
    stored = f" ({int(extras['num_contacts'][t])} in the file)" if "num_contacts" in extras else ""
    lines.append(f"contacts drawn: {contacts}{stored}")
    for key, label, unit in (
        ("contact_force", "‖contact force‖", " N"),
        ("compensation_force", "‖compensation force‖", " N"),
        ("compensation_torque", "‖compensation torque‖", " N·m"),
        ("residual_force", "‖residual force‖", " N"),
    ):
        if key in extras:
            lines.append(f"{label}: {_number(float(np.linalg.norm(extras[key][t])), unit, 3)}")
    return lines


def _check_errors(name: str, sequence: Sequence, errors: Mapping[str, Any]) -> dict[str, Any]:
    checked = {}
    for label, values in errors.items():
        array = np.asarray(values, dtype=np.float64)
        if array.shape != (sequence.num_frames,):
            raise SequenceError(
                f"errors[{label!r}]",
                f"of {name!r} has shape {array.shape}, not ({sequence.num_frames},)",
                "give one value per frame of the sequence",
            )
        checked[label] = array
    return checked


def _check_truth(name: str, sequence: Sequence, truth: Sequence) -> None:
    if truth.object != sequence.object or truth.num_frames != sequence.num_frames:
        raise SequenceError(
            "truth",
            f"of {name!r} is {truth.num_frames} frames of {truth.object!r}, the sequence "
            f"{sequence.num_frames} of {sequence.object!r}",
            "give the truth of the same object and frames",
        )


class Viewer:
    """The viewer's server, its scene and its panel.

    Args:
        host: Address to serve on (127.0.0.1: this machine only; 0.0.0.0: every interface).
        port: Port to serve on; the next free one when it is taken, any free one for 0.

    Attributes:
        url: The address a browser opens.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8080) -> None:
        if not 0 <= port <= 65535:
            raise ConfigError(f"port = {port!r}; choose a port in 0–65535 (0: any free port)")
        with contextlib.redirect_stdout(io.StringIO()):  # viser prints its own banner
            self._server = viser.ViserServer(host=host, port=port, label="hoic", verbose=False)
        scene = self._server.scene
        scene.set_up_direction("+z")
        scene.configure_environment_map(None)  # its pictures would come from the internet
        scene.configure_default_lights(enabled=True, cast_shadow=False)
        scene.add_light_ambient("/ambient", intensity=0.8)
        self._server.gui.configure_theme(show_share_button=False)
        shown = "localhost" if host in ("0.0.0.0", "::") else host
        self.url = f"http://{shown}:{self._server.get_port()}"
        self._lock = threading.RLock()
        self._entries: list[_Entry] = []
        self._sessions: dict[str, LiveSession] = {}
        self._sessions_opened = 0
        self._camera_target: FloatArray | None = None
        self._side_axis = np.array([1.0, 0.0, 0.0])
        self._closed = threading.Event()
        self._wake = threading.Event()
        gui = self._server.gui
        with gui.add_folder("timeline"):
            self._frame = gui.add_slider("frame", min=0, max=1, step=1, initial_value=0)
            self._play = gui.add_checkbox("play", initial_value=False)
            self._layout = gui.add_dropdown(
                "layout", (_OVERLAID, _SIDE_BY_SIDE), initial_value=_OVERLAID
            )
        with gui.add_folder("show"):
            self._show_truth = gui.add_checkbox("truth (ghost)", initial_value=True)
            self._show_contacts = gui.add_checkbox("contact points", initial_value=True)
            self._show_forces = gui.add_checkbox("force arrows", initial_value=True)
            self._follow_hand = gui.add_checkbox("camera follows the hand", initial_value=True)
        self._info = gui.add_markdown("No sequence yet.")
        self._frame.on_update(lambda _: self._draw_files())
        self._layout.on_update(lambda _: self._place_entries())
        for box in (self._show_truth, self._show_contacts, self._show_forces):
            box.on_update(lambda _: self._redraw_all())
        self._play.on_update(lambda _: self._wake.set())
        self._thread = threading.Thread(target=self._run, name="hoic-viewer", daemon=True)
        self._thread.start()

    @property
    def server(self) -> viser.ViserServer:
        """The viser server (for additions of one's own to the scene or the panel)."""
        return self._server

    def add_sequence(
        self,
        name: str,
        sequence: Sequence,
        truth: Sequence | None = None,
        errors: Mapping[str, Any] | None = None,
    ) -> None:
        """Adds a sequence to the shared timeline.

        Args:
            name: Its label (unique among the sequences).
            sequence: The sequence: drawn in the colours of its role (`palette.role_of`).
            truth: Its ground truth (a sequence whose pose fields are the truth, e.g.
                `hoic.evaluate.metrics.ground_truth_of(input)`), drawn as a ghost; none when
                None.
            errors: Per-frame numbers to list at the shown frame, by label with unit (e.g.
                ``{"fingertip error (mm)": (T,) array}``).

        Raises:
            ConfigError: If the name is taken.
            SequenceError: If the truth or an error curve does not match the sequence.
            AssetError: If the object is unknown.
        """
        if truth is not None:
            _check_truth(name, sequence, truth)
        checked = _check_errors(name, sequence, errors or {})
        with self._lock:
            if any(entry.name == name for entry in self._entries):
                raise ConfigError(f"sequence name {name!r} is taken; give each sequence its own")
            slot = len(self._entries)
            root = f"/sequences/{slot}"
            frame = self._server.scene.add_frame(root, show_axes=False)
            posed = PosedScene(sequence.object, sequence.hand_scale)
            pose = _Pose(self._server, f"{root}/pose", posed, role_of(sequence))
            entry = _Entry(name, sequence, truth, checked, frame, pose)
            if truth is not None:
                ghost_scene = PosedScene(truth.object, truth.hand_scale)
                entry.ghost = _Pose(self._server, f"{root}/truth", ghost_scene, Role.TRUTH)
            self._entries.append(entry)
            longest = max(e.sequence.num_frames for e in self._entries)
            self._frame.max = longest - 1
            opening = slice(0, max(2, round(_AIM_SECONDS * sequence.fps)))
            self._aim_camera(
                posed,
                _grasp_target(sequence.hand_root_pos[0], sequence.obj_pos[0]),
                sequence.hand_root_quat[opening],
            )
            self._place_entries()

    def show_frame(self, t: int) -> None:
        """Moves the sequences' timeline to frame `t` (as its slider does) and draws it.

        Raises:
            ConfigError: If `t` is outside the timeline (0 to the longest sequence's last frame).
        """
        last = int(self._frame.max) if self._entries else -1
        if not 0 <= t <= last:
            raise ConfigError(f"frame {t!r} is not on the timeline; choose 0 ≤ t ≤ {last}")
        self._frame.value = t

    def live_session(self, session_id: str, object_name: str, hand_scale: float) -> LiveSession:
        """Starts showing a live session: a tracker's frames and their refinement.

        Args:
            session_id: The session's name (unique among the open sessions).
            object_name: The object it tracks (built-in or imported).
            hand_scale: Size of its hand relative to hoic's.

        Raises:
            ConfigError: If a session of this id is open.
            AssetError: If the object is unknown.
        """
        with self._lock:
            if session_id in self._sessions:
                raise ConfigError(
                    f"session {session_id!r} is open; close it first or use another id"
                )
            root = f"/live/{self._sessions_opened}_{session_id}"
            session = LiveSession(self, root, session_id, object_name, hand_scale)
            self._sessions_opened += 1
            self._sessions[session_id] = session
            return session

    def close(self) -> None:
        """Stops the drawing thread and the server."""
        self._closed.set()
        self._wake.set()
        self._thread.join(timeout=5.0)
        with contextlib.redirect_stdout(io.StringIO()):
            self._server.stop()

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # Drawing (under the lock: the posed scenes and the handles are shared).

    def _aim_camera(self, posed: PosedScene, target: FloatArray, palm_quats: FloatArray) -> None:
        """Points the camera at `target` (the first pose shown) from beside its grasp: as the
        videos' grasp view (`hoic.render.video.GRASP_DIRECTION_PALM`), turned by the mean of
        the palm orientations `palm_quats` (N, 4); and draws the table's outline."""
        if self._camera_target is not None:
            return
        self._camera_target = target
        direction = np.mean(quat_to_matrix(palm_quats) @ GRASP_DIRECTION_PALM, axis=0)
        direction /= np.linalg.norm(direction)
        position = target + _CAMERA_DISTANCE * direction
        side = np.cross(-direction, (0.0, 0.0, 1.0))
        if np.linalg.norm(side) > 1e-6:
            self._side_axis = side / np.linalg.norm(side)
        camera = self._server.initial_camera
        camera.look_at, camera.position, camera.up = target, position, (0.0, 0.0, 1.0)
        camera.fov = _CAMERA_FOV
        for client in self._server.get_clients().values():
            client.camera.position, client.camera.look_at = position, target
            client.camera.fov = _CAMERA_FOV
        config = posed.scene.config
        if config.table_height is not None:
            x, y, _ = config.workspace
            self._server.scene.add_grid(
                "/table",
                width=0.8,
                height=0.6,
                cell_size=0.05,
                position=(x, y + 0.1, config.table_height),
            )

    def _follow(self, target: FloatArray) -> None:
        """Moves every browser's camera by as much as the followed grasp moved (with the
        "camera follows the hand" box ticked)."""
        if self._camera_target is None or not self._follow_hand.value:
            return
        shift = target - self._camera_target
        self._camera_target = target
        if np.linalg.norm(shift) < 1e-4:
            return
        for client in self._server.get_clients().values():
            with contextlib.suppress(AssertionError):  # a browser yet to report its camera
                client.camera.position = client.camera.position + shift

    def _place_entries(self) -> None:
        with self._lock:
            side = self._layout.value == _SIDE_BY_SIDE
            middle = (len(self._entries) - 1) / 2
            for slot, entry in enumerate(self._entries):
                offset = SIDE_BY_SIDE_SPACING * (slot - middle) if side else 0.0
                entry.frame.position = offset * self._side_axis
            self._draw_files()

    def _redraw_all(self) -> None:
        with self._lock:
            self._draw_files()
            for session in self._sessions.values():
                session._draw(force=True)

    def _draw_files(self) -> None:
        with self._lock, self._server.atomic():
            t = int(self._frame.value)
            lines = []
            for entry in self._entries:
                lines.extend(self._draw_entry(entry, t))
            if self._entries:
                first = self._entries[0].sequence
                k = min(t, first.num_frames - 1)
                self._follow(_grasp_target(first.hand_root_pos[k], first.obj_pos[k]))
            if self._entries:
                fps = self._entries[0].sequence.fps
                self._info.content = "\n".join([f"**frame {t}** · {t / fps:.2f} s", "", *lines])

    def _draw_entry(self, entry: _Entry, t: int) -> list[str]:
        sequence = entry.sequence
        k = min(t, sequence.num_frames - 1)
        pose = entry.pose.posed.pose(frame_state(sequence, k))
        entry.pose.draw(
            pose, _forces_of(sequence, k), self._show_contacts.value, self._show_forces.value
        )
        if entry.ghost is not None and entry.truth is not None:
            if self._show_truth.value and not self._ghost_drawn_before(entry):
                ghost = entry.ghost.posed.pose(frame_state(entry.truth, k))
                entry.ghost.draw(ghost, {}, False, False)
            else:
                entry.ghost.hide()
        role = role_of(sequence).value
        lines = [f"**{entry.name}** ({role}{', last frame' if k < t else ''})", ""]
        items = [f"{label}: {_number(float(v[k]))}" for label, v in entry.errors.items()]
        items += _frame_lines(sequence, k, entry.pose.contact_count)
        return [*lines, *(f"- {item}" for item in items), ""]

    def _ghost_drawn_before(self, entry: _Entry) -> bool:
        """Whether, overlaid, an earlier sequence draws the same truth already."""
        if self._layout.value == _SIDE_BY_SIDE:
            return False
        earlier = self._entries[: self._entries.index(entry)]
        return any(other.truth is entry.truth for other in earlier)

    def _run(self) -> None:
        """The drawing thread: plays the timeline and draws the live sessions' new frames."""
        last_step = time.perf_counter()
        while not self._closed.is_set():
            playing = self._play.value and bool(self._entries)
            self._wake.wait(timeout=_LIVE_DRAW_PERIOD if playing or self._sessions else 0.5)
            self._wake.clear()
            if self._closed.is_set():
                return
            try:
                if playing:
                    fps = self._entries[0].sequence.fps
                    now = time.perf_counter()
                    steps = int((now - last_step) * fps)
                    if steps:
                        last_step += steps / fps
                        self._frame.value = (int(self._frame.value) + steps) % (
                            int(self._frame.max) + 1
                        )
                else:
                    last_step = time.perf_counter()
                with self._lock:
                    sessions = list(self._sessions.values())
                for session in sessions:
                    session._draw()
            except Exception:  # a drawing error must not stop the viewer
                logger.exception("the viewer could not draw a frame")

    def _forget(self, session: LiveSession) -> None:
        with self._lock:
            self._sessions.pop(session.session_id, None)


@dataclass
class _LiveFrame:
    index: int
    tracked: HandObjectState | None
    refined: RefinedFrame


@dataclass
class _History:
    frames: deque[_LiveFrame] = field(default_factory=lambda: deque(maxlen=HISTORY_FRAMES))
    received: int = 0
    drawn: int = -1


class LiveSession:
    """One live session in the viewer: made by `Viewer.live_session`.

    `add_frame` may be called from any thread; it stores the frame in a bounded history
    (`HISTORY_FRAMES`) for the session's timeline and returns. The viewer's drawing thread
    draws the newest frame (while the session's "follow" box is ticked) or the frame the
    session's slider points at.

    `close()` removes the session's poses and panel from the viewer: a server that serves many
    sessions one after another keeps showing only the open ones.
    """

    def __init__(
        self, viewer: Viewer, root: str, session_id: str, object_name: str, hand_scale: float
    ) -> None:
        self.session_id = session_id
        self._viewer = viewer
        self._lock = threading.Lock()
        self._history = _History()
        self._last_draw = 0.0
        server = viewer.server
        self._root = server.scene.add_frame(root, show_axes=False)
        self._tracked = _Pose(
            server, f"{root}/tracked", PosedScene(object_name, hand_scale), Role.INPUT
        )
        self._refined = _Pose(
            server, f"{root}/refined", PosedScene(object_name, hand_scale), Role.REFINED
        )
        self._folder = server.gui.add_folder(f"live: {session_id}")
        with self._folder:
            self._slider = server.gui.add_slider("frame", min=0, max=1, step=1, initial_value=0)
            self._follow = server.gui.add_checkbox("follow", initial_value=True)
            self._info = server.gui.add_markdown("waiting for frames")
        self._slider.on_update(self._scrubbed)
        self._closed = False
        self._shown: int | None = None

    def add_frame(self, index: int, tracked: HandObjectState | None, refined: RefinedFrame) -> None:
        """Stores a refined frame (and the tracker's pose of it, None where the tracker lost
        it) for drawing; cheap and thread-safe."""
        with self._lock:
            self._history.frames.append(_LiveFrame(index, tracked, refined))
            self._history.received += 1
        self._viewer._wake.set()

    def _scrubbed(self, event: viser.GuiEvent) -> None:
        """A person moved the slider (not the drawing thread): stop following, draw it."""
        if event.client is None:
            return
        self._follow.value = False
        self._draw(force=True)

    def close(self) -> None:
        """Ends the session: its poses and its panel leave the viewer."""
        with self._viewer._lock:
            if self._closed:
                return
            self._closed = True
            self._viewer._forget(self)
            self._root.remove()
            self._folder.remove()

    @property
    def shown(self) -> int | None:
        """The index of the frame drawn now; None before the first."""
        return self._shown

    @property
    def frames_kept(self) -> int:
        """Frames in the history now (at most `HISTORY_FRAMES`)."""
        with self._lock:
            return len(self._history.frames)

    def _draw(self, force: bool = False) -> None:
        """Draws the newest frame (following) or the slider's, if there is something new."""
        now = time.perf_counter()
        with self._lock:
            history = self._history
            fresh = history.received != history.drawn
            if not history.frames or self._closed:
                return
            if not force and (not fresh or now - self._last_draw < _LIVE_DRAW_PERIOD):
                return
            frames = list(history.frames) if not self._follow.value else None
            newest = history.frames[-1]
            count = len(history.frames)
            history.drawn = history.received
        self._last_draw = now
        viewer = self._viewer
        with viewer._lock, viewer.server.atomic():
            if self._closed:
                return
            if frames is None:
                frame = newest
                self._slider.max = max(1, count - 1)
                self._slider.value = count - 1
            else:
                frame = frames[min(int(self._slider.value), count - 1)]
            self._draw_frame(frame)

    def _draw_frame(self, frame: _LiveFrame) -> None:
        viewer, refined = self._viewer, frame.refined
        contacts, forces = viewer._show_contacts.value, viewer._show_forces.value
        if frame.tracked is None:
            self._tracked.hide()
        else:
            self._tracked.draw(self._tracked.posed.pose(frame.tracked), {}, contacts, False)
        wrench = {
            "contact_force": refined.contact[:3],
            "compensation_force": refined.compensation[:3],
            "compensation_torque": refined.compensation[3:],
        }
        state = refined.state
        self._refined.draw(self._refined.posed.pose(state), wrench, contacts, forces)
        target = _grasp_target(state.hand_root_pos, state.obj_pos)
        viewer._aim_camera(self._refined.posed, target, np.asarray(state.hand_root_quat)[None])
        if not viewer._entries and next(iter(viewer._sessions.values()), None) is self:
            viewer._follow(target)
        lines = [
            f"**frame {frame.index}**{' (tracker lost it)' if frame.tracked is None else ''}",
            "",
            f"- contacts: {refined.num_contacts} (drawn: {self._refined.contact_count})",
            f"- ‖contact force‖: {np.linalg.norm(refined.contact[:3]):.3f} N",
            f"- ‖compensation force‖: {np.linalg.norm(refined.compensation[:3]):.3f} N",
            f"- ‖residual force‖: {np.linalg.norm(refined.residual[:3]):.3f} N",
        ]
        if refined.reset:
            lines.append("- **reset** to the input here")
        self._info.content = "\n".join(lines)
        self._shown = frame.index
