"""The kernels' named inputs: the entry point reads strided contact views correctly."""

from __future__ import annotations

import numba
import numpy as np

from hoic.envs.kernel_inputs import ContactArrays, entry_point


@numba.njit
def _weighted_sum(contacts: ContactArrays) -> float:  # pragma: no cover
    total = 0.0
    for i in range(contacts.geom.shape[0]):
        total += contacts.geom[i, 0] * contacts.frame[i, 0] + contacts.dist[i]
        total += contacts.efc_address[i] + contacts.dim[i] + contacts.friction[i, 0]
    return total + contacts.efc_force.sum()


def _contacts(records: np.ndarray) -> ContactArrays:
    return ContactArrays(
        records["geom"],
        records["frame"],
        records["pos"],
        records["dist"],
        records["efc_address"],
        records["dim"],
        records["friction"],
        np.arange(3.0),
    )


def test_entry_point_reads_strided_and_contiguous_contacts_alike() -> None:
    # an array of structs, as MuJoCo's contacts: each field a strided view
    dtype = np.dtype(
        [
            ("geom", np.int32, 2),
            ("frame", np.float64, 9),
            ("pos", np.float64, 3),
            ("dist", np.float64),
            ("efc_address", np.int32),
            ("dim", np.int32),
            ("friction", np.float64, 5),
        ]
    )
    rng = np.random.default_rng(0)
    records = np.zeros(4, dtype=dtype)
    for name in dtype.names:
        records[name] = rng.integers(1, 9, size=records[name].shape)
    strided = _contacts(records)
    assert not strided.frame.flags.c_contiguous
    single = _contacts(records[:1])  # one contact: numpy calls the views contiguous
    assert single.frame.flags.c_contiguous
    fast = entry_point(_weighted_sum, single)
    for contacts in (strided, single):
        assert fast(contacts) == _weighted_sum.py_func(contacts)


def test_type_key_tells_layouts_and_dtypes_apart() -> None:
    from hoic.envs.kernel_inputs import type_key

    a = np.zeros((4, 3))
    assert type_key((a, 1)) == type_key((np.ones((4, 3)), 2))
    assert type_key((a,)) != type_key((a[:, :2],))  # strided
    assert type_key((a,)) != type_key((a.astype(np.float32),))
    assert type_key((a,)) != type_key((a[0],))
