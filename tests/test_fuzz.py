"""Property-based fuzzing (Hypothesis) of the two doors data comes in by: the sequence loader
and the streaming refiner's push. Whatever arrives, the answer is a result or a `HoicError`
(never another exception), and a refused frame leaves the refiner as it was.

The default run tries 1,000 cases; ``-m slow`` (in CI) runs 23,000."""

from __future__ import annotations

import dataclasses
import io
import tempfile
import warnings
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from hoic.data import Sequence, load_sequence, save_sequence
from hoic.data.bundled import bundled_sequences
from hoic.data.sequence import POSE_FIELDS
from hoic.errors import HoicError, SequenceWarning
from hoic.policy import Policy
from hoic.refine import StreamingRefiner
from hoic.scene.state import HandObjectState, frame_state

KEYS = (
    *POSE_FIELDS,
    *(f"gt_{name}" for name in POSE_FIELDS),
    "format",
    "fps",
    "object",
    "valid",
    "meta",
    "camera_K",
    "camera_T_cw",
    "image_size",
    "reset",
    "num_contacts",
    "compensation_force",
    "surprise",
)
"""The file's keys (and one it does not know)."""

_FUZZ = {"deadline": None, "suppress_health_check": [HealthCheck.too_slow]}


def _clip() -> Sequence:
    return load_sequence(bundled_sequences("box")[0]).slice_frames(0, 8)


CLIP = _clip()
GOOD = CLIP.to_arrays()


def _good_bytes() -> bytes:
    with tempfile.TemporaryDirectory() as folder:
        path = save_sequence(CLIP, Path(folder) / "clip.npz")
        return path.read_bytes()


GOOD_BYTES = _good_bytes()

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
values = st.one_of(
    hnp.arrays(
        st.sampled_from([np.float64, np.float32, np.int64, np.bool_, np.int8]),
        hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=9),
        elements=None,
    ),
    hnp.arrays(
        np.float64,
        st.sampled_from([(8, 3), (8, 4), (8, 20), (8,), (3, 3), (4, 4)]),
        elements=floats,
    ),
    st.text(max_size=20).map(np.str_),
    floats.map(np.float64),
)
"""Arrays of any small shape, kind and content, the file's own shapes with any floats, strings
and scalars."""


@st.composite
def archives(draw: st.DrawFn) -> dict[str, object]:
    """A valid file's arrays with some replaced, removed or added."""
    arrays = dict(GOOD)
    for key in draw(st.lists(st.sampled_from(KEYS), max_size=4, unique=True)):
        if draw(st.booleans()) and key in arrays:
            del arrays[key]
        else:
            arrays[key] = draw(values)
    return arrays


def _load(data: bytes) -> Sequence | None:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "fuzz.npz"
        path.write_bytes(data)
        try:
            with warnings.catch_warnings():  # repaired values (clipped angles) are answers too
                warnings.simplefilter("ignore", SequenceWarning)
                return load_sequence(path)
        except HoicError as error:
            assert str(error)  # a message that names what is wrong
            return None


def _npz(arrays: dict[str, object]) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def _loads_archives(arrays: dict[str, object]) -> None:
    loaded = _load(_npz(arrays))
    if loaded is not None:  # what loads is a valid sequence: it saves and loads again
        assert np.isfinite(loaded.hand_root_pos).all()
        again = _load(_npz(loaded.to_arrays()))
        assert again is not None and np.array_equal(again.obj_pos, loaded.obj_pos)


def _loads_damaged_bytes(data: bytes) -> None:
    _load(data)


@st.composite
def damaged(draw: st.DrawFn) -> bytes:
    """A valid file cut short, with bytes overwritten, or with a member rewritten."""
    data = bytearray(GOOD_BYTES)
    how = draw(st.sampled_from(["truncate", "overwrite", "member"]))
    if how == "truncate":
        return bytes(data[: draw(st.integers(0, len(data) - 1))])
    if how == "overwrite":
        for _ in range(draw(st.integers(1, 8))):
            at = draw(st.integers(0, len(data) - 1))
            data[at] = draw(st.integers(0, 255))
        return bytes(data)
    buffer = io.BytesIO()  # a member whose .npy header or body is garbage
    with zipfile.ZipFile(io.BytesIO(GOOD_BYTES)) as source, zipfile.ZipFile(buffer, "w") as out:
        victim = draw(st.sampled_from(source.namelist()))
        for name in source.namelist():
            body = source.read(name)
            if name == victim:
                body = draw(st.binary(max_size=200)) + body[draw(st.integers(0, len(body))) :]
            out.writestr(name, body)
    return buffer.getvalue()


@dataclasses.dataclass
class _Stream:
    """One refiner that a whole fuzz run pushes into (a refused push must leave it usable)."""

    refiner: StreamingRefiner
    next_index: int = 0


@pytest.fixture(scope="module")
def stream(untrained_box_policy: Path) -> _Stream:
    refiner = StreamingRefiner(Policy.load(untrained_box_policy), "box", max_gap=0.2)
    refiner.push(frame_state(CLIP, 0), index=0)
    return _Stream(refiner, 1)


@st.composite
def pushes(draw: st.DrawFn) -> tuple[HandObjectState | None, dict[str, object]]:
    """A frame (often damaged: wrong shapes, non-finite values, millimetres, zero quaternions)
    and its place (an index near the next one, or a timestamp the stream has not used)."""
    frame = frame_state(CLIP, draw(st.integers(0, CLIP.num_frames - 1)))
    for name in draw(st.lists(st.sampled_from(POSE_FIELDS), max_size=2, unique=True)):
        width = np.size(getattr(frame, name))
        bad = draw(
            st.one_of(
                hnp.arrays(np.float64, st.integers(0, 24), elements=floats),
                hnp.arrays(np.float64, width, elements=floats),
                st.just(np.zeros(width)),
                st.just(1000.0 * np.asarray(getattr(frame, name))),
            )
        )
        frame = dataclasses.replace(frame, **{name: bad})
    place: dict[str, object] = {"valid": draw(st.booleans())}
    step = draw(st.sampled_from([None, -1, 0, 1, 1, 1, 2, 9]))
    if step is not None:
        place["index"] = step  # relative: made absolute against the stream below
    if draw(st.integers(0, 9)) == 0:
        place["timestamp"] = draw(st.one_of(floats, st.text(max_size=3), st.booleans()))
    if draw(st.integers(0, 19)) == 0:
        place["index"] = draw(st.one_of(floats, st.text(max_size=3), st.booleans()))
    return (None if draw(st.integers(0, 9)) == 0 else frame), place


def _pushes(stream: _Stream, pushed: tuple[HandObjectState | None, dict[str, object]]) -> None:
    frame, place = pushed
    refiner = stream.refiner
    if isinstance(place.get("index"), int) and not isinstance(place["index"], bool):
        place = {**place, "index": stream.next_index - 1 + place["index"]}
    before = refiner.num_frames
    try:
        refined = refiner.push(frame, **place)  # type: ignore[arg-type]
    except HoicError as error:
        assert str(error)
        assert refiner.num_frames == before  # refused: nothing of it was kept
        return
    assert refiner.num_frames > before
    stream.next_index = refiner.num_frames
    for out in refined:
        assert np.isfinite(out.state.obj_pos).all() and np.isfinite(out.state.hand_joints).all()


def _fuzz(strategy: st.SearchStrategy, examples: int) -> Callable:
    """A test of `body` on `examples` cases drawn from `strategy`."""

    def wrap(body: Callable) -> Callable:
        return settings(max_examples=examples, **_FUZZ)(given(strategy)(body))

    return wrap


@_fuzz(archives(), 400)
def test_the_loader_answers_every_archive(arrays: dict[str, object]) -> None:
    _loads_archives(arrays)


@_fuzz(damaged(), 300)
def test_the_loader_answers_every_damaged_file(data: bytes) -> None:
    _loads_damaged_bytes(data)


@pytest.mark.slow
@_fuzz(archives(), 10_000)
def test_the_loader_answers_every_archive_long(arrays: dict[str, object]) -> None:
    _loads_archives(arrays)


@pytest.mark.slow
@_fuzz(damaged(), 6_000)
def test_the_loader_answers_every_damaged_file_long(data: bytes) -> None:
    _loads_damaged_bytes(data)


def test_a_stream_answers_every_push(stream: _Stream) -> None:
    settings(max_examples=300, **_FUZZ)(given(pushes())(lambda p: _pushes(stream, p)))()


@pytest.mark.slow
def test_a_stream_answers_every_push_long(stream: _Stream) -> None:
    settings(max_examples=7_000, **_FUZZ)(given(pushes())(lambda p: _pushes(stream, p)))()
