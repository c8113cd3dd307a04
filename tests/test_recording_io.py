"""Rig recordings in HDF5 (specs/recording-format.md): round trips, other writers, and refusal of defects."""

from __future__ import annotations

import hashlib
import os
import time
from collections.abc import Callable

import h5py
import numpy as np
import pytest

from hiscli.errors import InputError
from hiscli.io import recording
from hiscli.io.recording import read_recording, write_recording
from hiscli.io.types import CHANNELS, Event, Recording, Step

FS = 200.0  # Hz
SHUFFLED = ["wheel_right", "sprung_right", "wheel_left", "sprung_left"]


def decay_recording(dtype: str = "f8", channels=CHANNELS) -> Recording:
    """A small valid free-decay recording: two events of 128 samples."""
    rng = np.random.default_rng(1)
    events = [
        Event(rng.normal(size=(128, len(channels))).astype(dtype), "left", 0.1),
        Event(rng.normal(size=(128, len(channels))).astype(dtype), "right"),
    ]
    return Recording(
        kind="free-decay",
        arrangement="anti-oppositional",
        dampers_installed=True,
        mass_config=4,
        mean_pressure_Pa=1.0e6,
        sample_rate_Hz=FS,
        channels=list(channels),
        sprung_sensor_offset_m=0.45,
        events=events,
        attrs={"synthetic": True, "description": "test", "created": "2024-05-01T10:00:00+00:00"},
    )


def sine_recording(dtype: str = "f8", channels=CHANNELS) -> Recording:
    """A small valid stepped-sine recording: steps at 2, 5 and 10 Hz, 240 samples each (>= 2 cycles)."""
    rng = np.random.default_rng(2)
    steps = [Step(rng.normal(size=(240, len(channels))).astype(dtype), f, 0.005) for f in (2.0, 5.0, 10.0)]
    return Recording(
        kind="stepped-sine",
        arrangement="none",
        dampers_installed=False,
        mass_config=1,
        mean_pressure_Pa=0.0,
        sample_rate_Hz=FS,
        channels=list(channels),
        sprung_sensor_offset_m=0.45,
        steps=steps,
        attrs={"rig": "UTS half-car", "software": "hiscli test"},
    )


def make(kind: str):
    return decay_recording() if kind == "decay" else sine_recording()


def sha256(path) -> str:
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


# ---------------------------------------------------------------------------------------------------------
# Round trips


@pytest.mark.parametrize("dtype", ["f4", "f8"])
@pytest.mark.parametrize("channels", [list(CHANNELS), SHUFFLED], ids=["ordered", "shuffled"])
@pytest.mark.parametrize("kind", ["decay", "sine"])
def test_round_trip(tmp_path, kind, dtype, channels):
    rec = decay_recording(dtype, channels) if kind == "decay" else sine_recording(dtype, channels)
    path = tmp_path / "rec.h5"
    write_recording(rec, path)
    back = read_recording(path)

    assert back.source == str(path)
    for name in ("kind", "arrangement", "dampers_installed", "mass_config", "mean_pressure_Pa"):
        assert getattr(back, name) == getattr(rec, name)
    assert back.sample_rate_Hz == rec.sample_rate_Hz
    assert back.sprung_sensor_offset_m == rec.sprung_sensor_offset_m
    assert back.channels == channels
    assert back.attrs == rec.attrs
    members, back_members = (rec.events, back.events) if kind == "decay" else (rec.steps, back.steps)
    assert len(back_members) == len(members)
    for i, (m, b) in enumerate(zip(members, back_members, strict=True)):
        assert b.name == f"{i:03d}"
        assert b.acceleration.dtype == np.dtype(dtype)
        np.testing.assert_array_equal(b.acceleration, m.acceleration)
        if kind == "decay":
            assert (b.impulse_side, b.impulse_time_s) == (m.impulse_side, m.impulse_time_s)
        else:
            assert (b.frequency_hz, b.amplitude_m) == (m.frequency_hz, m.amplitude_m)
    # the channel accessor finds the same column whatever the stored order
    data = back_members[0].acceleration
    np.testing.assert_array_equal(
        back.channel(data, "sprung_left"), rec.channel(members[0].acceleration, "sprung_left")
    )


def test_written_layout(tmp_path):
    path = tmp_path / "rec.h5"
    write_recording(decay_recording(), path)
    with h5py.File(path, "r") as f:
        assert f.attrs["format"] == "his-recording"
        assert f.attrs["format_version"] == 1
        assert [c for c in f.attrs["channels"]] == list(CHANNELS)
        assert set(f["events"]) == {"000", "001"}
        ds = f["events/000/acceleration"]
        assert (ds.compression, ds.compression_opts, ds.shuffle) == ("gzip", 4, True)
        assert f["events/000"].attrs["impulse_side"] == "left"
        assert "impulse_time_s" not in f["events/001"].attrs


@pytest.mark.slow
def test_written_bytes_are_reproducible(tmp_path):
    """Files get committed: writing the same recording twice gives the same bytes."""
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    write_recording(sine_recording(), a)
    time.sleep(1.05)  # any stored timestamp would now differ
    write_recording(sine_recording(), b)
    assert sha256(a) == sha256(b)


@pytest.mark.parametrize(
    "stored",
    [
        pytest.param(lambda names: np.array(names, dtype="S"), id="fixed-length-bytes"),
        pytest.param(lambda names: np.array(names, dtype=h5py.string_dtype()), id="vlen-unicode"),
        pytest.param(lambda names: np.array(names, dtype=h5py.string_dtype("ascii")), id="vlen-ascii-bytes"),
        pytest.param(lambda names: np.array([n.ljust(14) for n in names], dtype="S14"), id="space-padded"),
    ],
)
def test_channel_names_bytes_or_unicode(tmp_path, stored):
    path = tmp_path / "rec.h5"
    write_recording(decay_recording(channels=SHUFFLED), path)
    with h5py.File(path, "r+") as f:
        del f.attrs["channels"]
        f.attrs["channels"] = stored(SHUFFLED)
    assert read_recording(path).channels == SHUFFLED


def test_file_from_another_writer(tmp_path):
    """Plain h5py, following the spec but making other choices than write_recording does."""
    path = tmp_path / "other.h5"
    rng = np.random.default_rng(3)
    with h5py.File(path, "w") as f:
        f.attrs["format"] = np.bytes_("his-recording")  # fixed-length byte strings
        f.attrs["format_version"] = np.int32(1)
        f.attrs["kind"] = np.bytes_("free-decay")
        f.attrs["arrangement"] = "anti-synchronous"
        f.attrs["dampers_installed"] = np.int8(0)  # 0/1 integer for a bool
        f.attrs.create("mass_config", data=[2])  # a 1-element array, as MATLAB stores scalars
        f.attrs["mean_pressure_Pa"] = 800000  # an integer is a number
        f.attrs["sample_rate_Hz"] = np.float32(FS)
        f.attrs["channels"] = np.array(["sprung_right", "sprung_left"], dtype="S")  # only the two needed
        f.attrs["sprung_sensor_offset_m"] = 0.5
        f.attrs["operator"] = "someone"  # unknown: kept
        f.attrs["synthetic"] = np.bool_(False)
        events = f.create_group("events")
        for name in ("1000", "998", "999"):  # numeric, not alphabetical, order
            g = events.create_group(name)
            g.create_dataset("acceleration", data=rng.normal(size=(100, 2)).astype(">f8"))  # big-endian
            g.attrs["impulse_side"] = np.bytes_("right")
            g.attrs["note"] = "unknown member attribute"
    rec = read_recording(path)
    assert rec.kind == "free-decay" and rec.arrangement == "anti-synchronous"
    assert rec.dampers_installed is False and rec.mass_config == 2 and rec.mean_pressure_Pa == 8.0e5
    assert rec.channels == ["sprung_right", "sprung_left"]
    assert [e.name for e in rec.events] == ["998", "999", "1000"]
    assert all(e.impulse_side == "right" and e.impulse_time_s is None for e in rec.events)
    assert rec.attrs == {"operator": "someone", "synthetic": False}
    assert rec.events[0].acceleration.dtype == np.dtype("f8")
    bounce, roll = rec.bounce_roll(rec.events[0].acceleration)
    assert bounce.shape == roll.shape == (100,)


def test_reading_never_writes(tmp_path, monkeypatch):
    """The file is opened read-only ("r") and its bytes are unchanged; a read-only file is readable."""
    path = tmp_path / "rec.h5"
    write_recording(sine_recording(), path)
    before = sha256(path)
    os.chmod(path, 0o444)
    modes = []
    real_file = h5py.File

    def spy(name, mode=None, *args, **kwargs):
        modes.append(mode)
        return real_file(name, mode, *args, **kwargs)

    monkeypatch.setattr(h5py, "File", spy)
    try:
        read_recording(path)
    finally:
        os.chmod(path, 0o644)
    assert modes == ["r"]
    assert sha256(path) == before


# ---------------------------------------------------------------------------------------------------------
# Writing is atomic and writes only valid recordings


def test_failed_write_keeps_old_file_and_leaves_nothing(tmp_path, monkeypatch):
    path = tmp_path / "rec.h5"
    write_recording(decay_recording(), path)
    before = sha256(path)

    def crash(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(recording.os, "replace", crash)
    with pytest.raises(InputError) as err:
        write_recording(sine_recording(), path)
    assert err.value.where == str(path)
    assert sha256(path) == before
    assert os.listdir(tmp_path) == ["rec.h5"]  # no temporary file left behind


def test_invalid_recording_is_not_written(tmp_path):
    rec = decay_recording()
    rec.events[1].acceleration[7, 2] = np.nan
    path = tmp_path / "rec.h5"
    with pytest.raises(InputError) as err:
        write_recording(rec, path)
    assert err.value.where == f"{path}:/events/001"
    assert "wheel_left" in err.value.what and "NaN" in err.value.what
    assert os.listdir(tmp_path) == []


# ---------------------------------------------------------------------------------------------------------
# Defects: each mutation breaks a valid file in one way; the error names the file and the object


def set_attr(name: str, value, obj: str = "/") -> Callable[[h5py.File], None]:
    def mutate(f):
        if name in f[obj].attrs:
            del f[obj].attrs[name]
        f[obj].attrs[name] = value

    return mutate


def del_attr(name: str, obj: str = "/") -> Callable[[h5py.File], None]:
    def mutate(f):
        del f[obj].attrs[name]

    return mutate


def set_data(member: str, data) -> Callable[[h5py.File], None]:
    def mutate(f):
        del f[member]["acceleration"]
        f[member].create_dataset("acceleration", data=data)

    return mutate


def edit_data(member: str, row: int, col: int, value: float) -> Callable[[h5py.File], None]:
    def mutate(f):
        ds = f[member]["acceleration"]
        data = ds[()]
        data[row, col] = value
        ds[...] = data

    return mutate


def both(*mutations) -> Callable[[h5py.File], None]:
    def mutate(f):
        for m in mutations:
            m(f)

    return mutate


def drop_channel(kind: str, channel: str) -> Callable[[h5py.File], None]:
    """Remove one channel consistently: from `channels` and from every dataset."""
    group = "events" if kind == "decay" else "steps"

    def mutate(f):
        names = [c for c in CHANNELS if c != channel]
        keep = [CHANNELS.index(c) for c in names]
        f.attrs["channels"] = np.array(names, dtype=h5py.string_dtype())
        for m in f[group].values():
            data = m["acceleration"][()][:, keep]
            del m["acceleration"]
            m.create_dataset("acceleration", data=data)

    return mutate


def empty_group(name: str) -> Callable[[h5py.File], None]:
    def mutate(f):
        del f[name]
        f.create_group(name)

    return mutate


def delete(name: str) -> Callable[[h5py.File], None]:
    def mutate(f):
        del f[name]

    return mutate


def add_member_dataset(f):
    f["events"].create_dataset("002", data=np.zeros((128, 4)))


def add_member_named_abc(f):
    f.copy(f["events/000"], "events/abc")


def add_dangling_link(f):
    f["events/002"] = h5py.SoftLink("/nowhere")


def make_3d(f):
    set_data("events/000", np.zeros((128, 4, 1)))(f)


RAND = np.random.default_rng(4)

# (id, base kind, mutation, where suffix after the file name, fragment of `what`)
DEFECTS = [
    # root attributes: wrong values
    ("format-wrong", "decay", set_attr("format", "his-recordings"), "", "expected 'his-recording'"),
    ("format-version-4", "decay", set_attr("format_version", 4), "", "format_version is 4, not supported"),
    ("format-version-3", "decay", set_attr("format_version", 3), "",
     "root attribute vehicle is missing (format_version 3: a vehicle recording)"),
    ("kind-unknown", "decay", set_attr("kind", "impulse"), "", "kind is 'impulse'"),
    ("arrangement-unknown", "decay", set_attr("arrangement", "oppositional"), "", "arrangement is"),
    ("mass-config-zero", "decay", set_attr("mass_config", 0), "", "mass_config is 0"),
    ("dampers-2", "decay", set_attr("dampers_installed", 2), "", "dampers_installed must be a boolean"),
    ("pressure-negative", "decay", set_attr("mean_pressure_Pa", -1.0), "", "mean_pressure_Pa is -1"),
    ("pressure-nan", "decay", set_attr("mean_pressure_Pa", np.nan), "", "mean_pressure_Pa is nan"),
    ("pressure-without-hydraulics", "sine", set_attr("mean_pressure_Pa", 1e6), "", "must be 0 when"),
    ("rate-zero", "decay", set_attr("sample_rate_Hz", 0.0), "", "sample_rate_Hz is 0"),
    ("rate-negative", "decay", set_attr("sample_rate_Hz", -200.0), "", "sample_rate_Hz is -200"),
    ("rate-nan", "decay", set_attr("sample_rate_Hz", np.nan), "", "sample_rate_Hz is nan"),
    ("rate-inf", "decay", set_attr("sample_rate_Hz", np.inf), "", "sample_rate_Hz is inf"),
    (
        "offset-negative",
        "decay",
        set_attr("sprung_sensor_offset_m", -0.45),
        "",
        "sprung_sensor_offset_m is -0.45",
    ),
    ("offset-zero", "decay", set_attr("sprung_sensor_offset_m", 0.0), "", "sprung_sensor_offset_m is 0"),
    # channels
    (
        "channels-fewer-than-columns",
        "decay",
        set_attr("channels", np.array(CHANNELS[:3], dtype=h5py.string_dtype())),
        ":/events/000",
        "has 4 columns but root attribute channels names 3",
    ),
    (
        "channel-unknown",
        "decay",
        set_attr("channels", np.array([*CHANNELS[:3], "wheel_middle"], dtype=h5py.string_dtype())),
        "",
        "unknown channel 'wheel_middle'",
    ),
    (
        "channel-duplicated",
        "decay",
        set_attr("channels", np.array([*CHANNELS[:3], "wheel_left"], dtype="S")),
        "",
        "channel 'wheel_left' more than once",
    ),
    ("decay-lacks-sprung-right", "decay", drop_channel("decay", "sprung_right"), "", "lacks sprung_right"),
    ("sine-lacks-wheel-right", "sine", drop_channel("sine", "wheel_right"), "", "lacks wheel_right"),
    ("sine-lacks-wheel-left", "sine", drop_channel("sine", "wheel_left"), "", "lacks wheel_left"),
    # samples
    ("nan-sample", "decay", edit_data("events/001", 5, 1, np.nan), ":/events/001", "sprung_right, has NaN"),
    (
        "inf-sample",
        "sine",
        edit_data("steps/002", 9, 3, -np.inf),
        ":/steps/002",
        "wheel_right, has an infinite",
    ),
    ("dataset-empty", "decay", set_data("events/000", np.zeros((0, 4))), ":/events/000", "is empty"),
    ("dataset-1d", "decay", set_data("events/000", np.zeros(128)), ":/events/000", "one-dimensional"),
    ("dataset-3d", "decay", make_3d, ":/events/000", "has shape (128, 4, 1)"),
    (
        "dataset-strings",
        "decay",
        set_data("events/001", np.full((128, 4), b"x", dtype="S1")),
        ":/events/001",
        "dtype |S1",
    ),
    ("dataset-ints", "sine", set_data("steps/000", np.zeros((240, 4), "i2")), ":/steps/000", "dtype int16"),
    (
        "dataset-missing",
        "decay",
        delete("events/001/acceleration"),
        ":/events/001",
        "acceleration is missing",
    ),
    # too few samples
    (
        "decay-63-samples",
        "decay",
        set_data("events/001", RAND.normal(size=(63, 4))),
        ":/events/001",
        "63 samples",
    ),
    (
        "sine-under-2-cycles",
        "sine",
        set_data("steps/000", RAND.normal(size=(199, 4))),  # 2 Hz at 200 Hz needs 200 samples
        ":/steps/000",
        "1.99 cycles of 2 Hz",
    ),
    (
        "sine-15-samples",
        "sine",
        both(set_attr("frequency_Hz", 50.0, "steps/001"), set_data("steps/001", RAND.normal(size=(15, 4)))),
        ":/steps/001",
        "15 samples",
    ),
    # stepped-sine attributes
    (
        "frequency-missing",
        "sine",
        del_attr("frequency_Hz", "steps/001"),
        ":/steps/001",
        "frequency_Hz is missing",
    ),
    (
        "frequency-zero",
        "sine",
        set_attr("frequency_Hz", 0.0, "steps/001"),
        ":/steps/001",
        "frequency_Hz is 0",
    ),
    (
        "frequency-negative",
        "sine",
        set_attr("frequency_Hz", -5.0, "steps/001"),
        ":/steps/001",
        "frequency_Hz is -5",
    ),
    (
        "frequency-nan",
        "sine",
        set_attr("frequency_Hz", np.nan, "steps/001"),
        ":/steps/001",
        "frequency_Hz is nan",
    ),
    (
        "frequency-inf",
        "sine",
        set_attr("frequency_Hz", np.inf, "steps/001"),
        ":/steps/001",
        "frequency_Hz is inf",
    ),
    (
        "frequency-string",
        "sine",
        set_attr("frequency_Hz", "5 Hz", "steps/001"),
        ":/steps/001",
        "must be a number",
    ),
    (
        "frequency-above-nyquist",
        "sine",
        set_attr("frequency_Hz", 100.0, "steps/001"),
        ":/steps/001",
        "Nyquist",
    ),
    (
        "amplitude-missing",
        "sine",
        del_attr("amplitude_m", "steps/002"),
        ":/steps/002",
        "amplitude_m is missing",
    ),
    ("amplitude-zero", "sine", set_attr("amplitude_m", 0.0, "steps/002"), ":/steps/002", "amplitude_m is 0"),
    # free-decay attributes
    (
        "side-missing",
        "decay",
        del_attr("impulse_side", "events/000"),
        ":/events/000",
        "impulse_side is missing",
    ),
    (
        "side-invalid",
        "decay",
        set_attr("impulse_side", "middle", "events/000"),
        ":/events/000",
        "is 'middle'",
    ),
    (
        "side-ill-typed",
        "decay",
        set_attr("impulse_side", 1, "events/000"),
        ":/events/000",
        "must be a string",
    ),
    (
        "impulse-time-outside",
        "decay",
        set_attr("impulse_time_s", 5.0, "events/000"),
        ":/events/000",
        "outside the recording",
    ),
    # groups and members
    ("events-missing", "decay", delete("events"), ":/events", "group is missing"),
    ("events-empty", "decay", empty_group("events"), ":/events", "no members"),
    ("steps-missing", "sine", delete("steps"), ":/steps", "group is missing"),
    ("steps-empty", "sine", empty_group("steps"), ":/steps", "no members"),
    ("member-not-group", "decay", add_member_dataset, ":/events/002", "is not a group"),
    ("member-dangling-link", "decay", add_dangling_link, ":/events/002", "broken link"),
    ("member-name-not-number", "decay", add_member_named_abc, ":/events/abc", "not a number"),
    # optional attributes the spec types
    ("synthetic-ill-typed", "decay", set_attr("synthetic", "yes"), "", "synthetic must be a boolean"),
    ("created-not-iso", "decay", set_attr("created", "yesterday"), "", "not an ISO 8601"),
    ("rig-ill-typed", "sine", set_attr("rig", 3), "", "rig must be a string"),
]

# each required root attribute given a value of the wrong type
ILL_TYPED = [
    ("format", 5, "must be a string"),
    ("format_version", "1", "must be an integer"),
    ("format_version", 1.0, "must be an integer"),
    ("kind", 3, "must be a string"),
    ("arrangement", 1.5, "must be a string"),
    ("dampers_installed", "yes", "must be a boolean"),
    ("mass_config", "four", "must be an integer"),
    ("mass_config", 2.5, "must be an integer"),
    ("mean_pressure_Pa", "high", "must be a number"),
    ("sample_rate_Hz", "fast", "must be a number"),
    ("channels", 5, "must be a 1-D array of strings"),
    ("channels", np.arange(4), "must be an array of strings"),
    ("channels", np.array([["sprung_left", "sprung_right"]], dtype="S"), "must be a 1-D array"),
    ("sprung_sensor_offset_m", "wide", "must be a number"),
]


def break_file(tmp_path, kind: str, mutate) -> str:
    path = tmp_path / f"{kind}.h5"
    write_recording(make(kind), path)
    with h5py.File(path, "r+") as f:
        mutate(f)
    return str(path)


def assert_refused(path: str, where_suffix: str, fragment: str) -> None:
    with pytest.raises(InputError) as err:
        read_recording(path)
    e = err.value
    assert e.where == path + where_suffix, str(e)
    assert fragment in e.what, str(e)
    assert str(e).startswith(path) and "\n" not in str(e)


@pytest.mark.parametrize(
    "kind, mutate, where_suffix, fragment", [d[1:] for d in DEFECTS], ids=[d[0] for d in DEFECTS]
)
def test_defect_is_refused(tmp_path, kind, mutate, where_suffix, fragment):
    assert_refused(break_file(tmp_path, kind, mutate), where_suffix, fragment)


@pytest.mark.parametrize("kind", ["decay", "sine"])
@pytest.mark.parametrize("name", recording.REQUIRED_ATTRS)
def test_missing_root_attribute(tmp_path, kind, name):
    assert_refused(break_file(tmp_path, kind, del_attr(name)), "", f"root attribute {name} is missing")


@pytest.mark.parametrize("name, value, fragment", ILL_TYPED, ids=[f"{n}={v!r}"[:40] for n, v, _ in ILL_TYPED])
def test_ill_typed_root_attribute(tmp_path, name, value, fragment):
    assert_refused(
        break_file(tmp_path, "decay", set_attr(name, value)), "", f"root attribute {name} {fragment}"
    )


def test_missing_file(tmp_path):
    assert_refused(str(tmp_path / "nope.h5"), "", "no such file")


def test_not_hdf5(tmp_path):
    path = tmp_path / "notes.h5"
    path.write_text("not an HDF5 file\n")
    assert_refused(str(path), "", "not an HDF5 file")


def test_directory(tmp_path):
    assert_refused(str(tmp_path), "", "is a directory")


def test_truncated_hdf5(tmp_path):
    path = tmp_path / "cut.h5"
    write_recording(decay_recording(), path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError) as err:
        read_recording(path)
    assert err.value.where.startswith(str(path)) and "\n" not in str(err.value)


# ---------------------------------------------------------------------------------------------------------
# Memory limit


def test_oversize_dataset_is_refused_before_loading(tmp_path):
    """A dataset claiming 320 GB (chunked, nothing stored) is refused from its shape alone."""
    path = tmp_path / "huge.h5"
    write_recording(decay_recording(), path)
    with h5py.File(path, "r+") as f:
        del f["events/001/acceleration"]
        f["events/001"].create_dataset("acceleration", shape=(10**10, 4), dtype="f8", chunks=(1024, 4))
    assert os.path.getsize(path) < 1_000_000
    assert_refused(str(path), ":/events/001", "more than the limit of 2147483648 bytes")  # nothing read


def test_memory_limit_counts_the_whole_file(tmp_path, monkeypatch):
    path = tmp_path / "rec.h5"
    write_recording(decay_recording(), path)  # two events of 128 x 4 float64: 4096 bytes each
    monkeypatch.setattr(recording, "MAX_BYTES", 6000)
    assert_refused(str(path), ":/events/001", "8192 bytes")
    assert len(read_recording(path, max_bytes=8192).events) == 2
