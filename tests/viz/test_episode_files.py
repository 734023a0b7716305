"""Episode files (`marjam.episodes`): written atomically with a checksum, read back without
unpickling anything, and every damaged, truncated, foreign or inconsistent file refused with a
`BadFile` naming it (and the entry or key) -- by the library and by `marjam replay` (exit 2)."""

import dataclasses
import io
import json
import warnings
import zipfile

import numpy as np
import pytest
from conftest import short_episode

from marjam.cli import main
from marjam.episodes import load_episode, load_episodes, save_episode
from marjam.errors import BadFile
from marjam.files import UncheckedFile, array_digest

SLOTS = 5


@pytest.fixture(scope="module")
def episode():
    return short_episode("hover", SLOTS)


@pytest.fixture
def saved(episode, tmp_path):
    return save_episode(episode, tmp_path / "episodes")


def entries(path):
    """Every entry of an .npz as (meta text, arrays dict, stored checksum or None)."""
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files if k not in ("meta", "sha256")}
        return str(data["meta"]), arrays, (str(data["sha256"]) if "sha256" in data.files else None)


def write_npz(path, meta_text, arrays, checksum="recompute", **extra):
    """An .npz like `save_episode`'s, from parts; the checksum recomputed unless given (None: none)."""
    if checksum == "recompute":
        checksum = array_digest(meta_text, arrays)
    parts = {"meta": np.array(meta_text), **arrays, **extra}
    if checksum is not None:
        parts["sha256"] = np.array(checksum)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **parts)
    path.write_bytes(buffer.getvalue())
    return path


def refused(path, *words):
    """Assert `load_episodes(path)` raises BadFile naming the file and each of `words`."""
    with pytest.raises(BadFile) as info:
        load_episodes(path)
    message = str(info.value)
    assert str(path) in message, message
    for word in words:
        assert word in message, message
    return message


def replay_refuses(path, tmp_path, capsys):
    """`marjam replay PATH --png FILE` exits 2 naming the file, and draws nothing."""
    png = tmp_path / "x.png"
    assert main(["replay", str(path), "--png", str(png)]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "Traceback" not in err
    assert not png.exists()
    return err


# --- a good file ----------------------------------------------------------------------------


def test_a_saved_episode_loads_back_identical_and_verified(episode, saved):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a checked file: no UncheckedFile warning
        loaded, = load_episodes(saved)
    assert (loaded.seed, loaded.policy, loaded.agents, loaded.eves) == (episode.seed, "hover", ["alice", "bob_0"],
                                                                        ["eve_0"])
    assert loaded.scenario == episode.scenario
    for name, array in episode.arrays.items():
        np.testing.assert_array_equal(loaded.arrays[name], array, err_msg=name)
        assert loaded.arrays[name].flags.writeable


def test_the_checksum_covers_the_meta_string_and_the_arrays(saved):
    meta, arrays, checksum = entries(saved)
    assert checksum == array_digest(meta, arrays) and len(checksum) == 64


def test_save_writes_atomically_leaving_no_temporary_file(episode, tmp_path):
    folder = tmp_path / "episodes"
    save_episode(episode, folder)
    save_episode(episode, folder)  # over the first
    assert [p.name for p in folder.iterdir()] == [f"episode_{episode.seed}.npz"]


def test_a_file_written_before_checksums_loads_with_a_warning(saved):
    meta, arrays, _ = entries(saved)
    write_npz(saved, meta, arrays, checksum=None)
    with pytest.warns(UncheckedFile, match="written before marjam kept checksums"):
        loaded = load_episode(saved)
    np.testing.assert_array_equal(loaded.reward, arrays["reward"])


# --- damaged files ----------------------------------------------------------------------------


def _data_offset(path, member):
    """Where `member`'s compressed data starts in the zip file, and its length."""
    with zipfile.ZipFile(path) as z:
        info = z.getinfo(member)
    raw = path.read_bytes()
    name_len, extra_len = int.from_bytes(raw[info.header_offset + 26:info.header_offset + 28], "little"), \
        int.from_bytes(raw[info.header_offset + 28:info.header_offset + 30], "little")
    return info.header_offset + 30 + name_len + extra_len, info.compress_size


@pytest.mark.parametrize("member", ["meta.npy", "reward.npy", "uav_pos.npy", "sha256.npy"])
@pytest.mark.parametrize("where", [0.1, 0.5, 0.9])
def test_a_flipped_byte_inside_an_entry_is_refused(saved, member, where):
    start, length = _data_offset(saved, member)
    raw = bytearray(saved.read_bytes())
    raw[start + int(where * (length - 1))] ^= 0xFF
    saved.write_bytes(bytes(raw))
    refused(saved)


def test_a_flipped_byte_anywhere_is_refused_or_changes_nothing(episode, saved):
    """Every 11th byte flipped in turn: a BadFile naming the file, or (a byte the zip format does
    not check, such as a timestamp) the very same episode; never another exception."""
    original = saved.read_bytes()
    loaded = 0
    for offset in range(0, len(original), 11):
        raw = bytearray(original)
        raw[offset] ^= 0x55
        saved.write_bytes(bytes(raw))
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                again = load_episode(saved)
        except BadFile as exc:
            assert str(saved) in str(exc)
            continue
        loaded += 1
        for name, array in episode.arrays.items():
            np.testing.assert_array_equal(again.arrays[name], array, err_msg=f"offset {offset}: {name}")
    assert loaded < len(original) // 11 / 2  # most flips are caught


@pytest.mark.parametrize("keep", [1, 4, 30, 0.5, -22, -1])
def test_a_truncated_file_is_refused(saved, keep):
    raw = saved.read_bytes()
    saved.write_bytes(raw[:keep if isinstance(keep, int) else int(len(raw) * keep)])
    refused(saved)


def test_an_empty_file_is_refused(saved, tmp_path, capsys):
    saved.write_bytes(b"")
    refused(saved, "empty")
    replay_refuses(saved, tmp_path, capsys)


def test_a_zip_that_is_not_an_npz_is_refused(tmp_path, capsys):
    path = tmp_path / "episode_1.npz"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("hello.txt", "not an array")
    refused(path, "hello.txt", "not a NumPy array")
    replay_refuses(path, tmp_path, capsys)


def test_an_npz_entry_that_is_not_an_npy_array_is_refused(saved):
    meta, arrays, _ = entries(saved)
    with zipfile.ZipFile(saved, "w") as z:
        z.writestr("meta.npy", b"definitely not a NumPy header")
        for name, array in arrays.items():
            buffer = io.BytesIO()
            np.save(buffer, array)
            z.writestr(f"{name}.npy", buffer.getvalue())
    refused(saved, "meta", "corrupt")


def test_a_single_npy_array_is_refused(tmp_path, capsys):
    path = tmp_path / "episode_1.npz"
    with open(path, "wb") as f:
        np.save(f, np.zeros(3))
    refused(path, "a single NumPy array")
    replay_refuses(path, tmp_path, capsys)


def test_another_kind_of_file_is_refused(tmp_path, capsys):
    path = tmp_path / "episode_1.npz"
    path.write_text('{"a JSON file": true}\n')
    refused(path, "not a NumPy .npz archive")
    replay_refuses(path, tmp_path, capsys)


# --- the meta -----------------------------------------------------------------------------------


def _with_meta(saved, change):
    meta, arrays, _ = entries(saved)
    data = json.loads(meta)
    text = change(data)
    write_npz(saved, json.dumps(data) if text is None else text, arrays)
    return saved


META = [
    (lambda m: "{not json", ["meta", "not valid JSON"]),
    (lambda m: "[1, 2, 3]", ["meta", "JSON mapping"]),
    (lambda m: m.pop("agents") and None, ["'agents'"]),
    (lambda m: m.pop("scenario") and None, ["'scenario'"]),
    (lambda m: m.update(agents="alice") or None, ["'agents'", "expected list"]),
    (lambda m: m.update(agents=["alice", 3]) or None, ["'agents'", "names"]),
    (lambda m: m.update(eves=[]) or None, ["'eves'"]),
    (lambda m: m.update(seed="7") or None, ["'seed'", "expected int"]),
    (lambda m: m.update(seed=True) or None, ["'seed'", "expected int"]),
    (lambda m: m.update(policy=None) or None, ["'policy'", "expected str"]),
    (lambda m: m.update(format=2) or None, ["episode format 2", "reads 1"]),
    (lambda m: m["scenario"]["time"].update(slots="5") or None, ["time.slots"]),
    (lambda m: m["scenario"]["time"].update(slots=10**9) or None, ["time.slots"]),
]


@pytest.mark.parametrize(("change", "words"), META, ids=[" ".join(w) for _, w in META])
def test_a_bad_meta_is_refused_naming_the_key(saved, change, words):
    refused(_with_meta(saved, change), *words)


def test_meta_missing_agents_is_refused_by_replay_too(saved, tmp_path, capsys):
    _with_meta(saved, lambda m: m.pop("agents") and None)
    assert "'agents'" in replay_refuses(saved, tmp_path, capsys)


def test_a_meta_without_time_slots_means_the_default_100(saved):
    _with_meta(saved, lambda m: m["scenario"].pop("time") and None)
    refused(saved, "uav_pos has shape (6, 2, 3), expected (101, 2, 3) for 100 slots")


# --- the arrays ---------------------------------------------------------------------------------


def _with_arrays(saved, change, **kwargs):
    meta, arrays, _ = entries(saved)
    change(arrays)
    write_npz(saved, meta, arrays, **kwargs)
    return saved


ARRAYS = [
    (lambda a: a.update(reward=a["reward"][:-1]),
     "reward has shape (4,), expected (5,) for 5 slots, 2 UAVs and 1 Eve"),
    (lambda a: a.update(uav_pos=a["uav_pos"][:2]), "uav_pos has shape (2, 2, 3), expected (6, 2, 3)"),
    (lambda a: a.update(uav_pos=np.zeros((6, 3, 3))), "uav_pos has shape (6, 3, 3), expected (6, 2, 3)"),
    (lambda a: a.update(eve_estimate_kind=np.zeros((6, 2), dtype=np.int8)), "eve_estimate_kind has shape (6, 2)"),
    (lambda a: a.update(rate_mu=a["rate_mu"][:, None]), "rate_mu has shape (5, 1), expected (5,)"),
    (lambda a: a.update(secrecy=np.array(["a"] * SLOTS)), "secrecy: has dtype <U1, expected a numeric array"),
    (lambda a: a.pop("rate_mu"), "missing arrays rate_mu"),
    (lambda a: a.update(extra=np.zeros(3)), "'extra' is not one of an episode's arrays"),
]


@pytest.mark.parametrize(("change", "words"), ARRAYS, ids=[w.split(":")[0].split(" ")[0] for _, w in ARRAYS])
def test_arrays_that_disagree_with_the_meta_are_refused_though_the_checksum_matches(saved, change, words):
    refused(_with_arrays(saved, change), words)


def test_a_shortened_array_is_refused_by_replay(saved, tmp_path, capsys):
    _with_arrays(saved, lambda a: a.update(reward=a["reward"][:-1]))
    assert "reward has shape (4,)" in replay_refuses(saved, tmp_path, capsys)


def test_a_changed_array_with_the_old_checksum_is_corrupt(saved, tmp_path, capsys):
    _, _, checksum = entries(saved)
    _with_arrays(saved, lambda a: a["reward"].__setitem__(0, 1e6), checksum=checksum)
    refused(saved, "corrupt: checksum mismatch")
    assert "checksum mismatch" in replay_refuses(saved, tmp_path, capsys)


def test_a_checksum_that_is_not_a_string_is_refused(saved):
    _with_arrays(saved, lambda a: None, checksum=None, sha256=np.zeros(4))
    refused(saved, "sha256", "expected a string")


class Trap:
    """Unpickling this would flip `SPRUNG`: `load_episode` must never unpickle."""

    SPRUNG = False

    def __setstate__(self, state):
        Trap.SPRUNG = True


def test_an_object_array_is_refused_without_being_unpickled(saved, tmp_path, capsys):
    meta, arrays, _ = entries(saved)
    arrays["reward"] = np.array([Trap()] * SLOTS, dtype=object)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, meta=np.array(meta), **arrays)  # numpy pickles an object array
    saved.write_bytes(buffer.getvalue())
    refused(saved, "reward", "object (pickled)")
    replay_refuses(saved, tmp_path, capsys)
    assert not Trap.SPRUNG


def test_a_pickled_meta_is_refused_without_being_unpickled(saved):
    _, arrays, _ = entries(saved)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, meta=np.array([Trap()], dtype=object), **arrays)
    saved.write_bytes(buffer.getvalue())
    refused(saved, "meta", "expected a string")
    assert not Trap.SPRUNG


# --- folders and paths ----------------------------------------------------------------------------


def test_a_folder_with_one_bad_file_is_refused_naming_that_file(episode, tmp_path, capsys):
    folder = tmp_path / "episodes"
    for seed in (1, 2, 3):
        save_episode(dataclasses.replace(episode, seed=seed), folder)
    bad = folder / "episode_2.npz"
    bad.write_bytes(bad.read_bytes()[:100])
    message = refused(folder)
    assert str(bad) in message and "episode_1.npz" not in message and "episode_3.npz" not in message
    assert str(bad) in replay_refuses(folder, tmp_path, capsys)


def test_a_folder_file_not_named_by_its_seed_is_refused_by_name(episode, tmp_path):
    folder = tmp_path / "episodes"
    save_episode(episode, folder)
    (folder / "episode_copy.npz").write_bytes((folder / f"episode_{episode.seed}.npz").read_bytes())
    refused(folder, "episode_copy.npz", "episode_<seed>.npz")


def test_a_folder_without_episodes_and_a_missing_path_are_refused(tmp_path, capsys):
    refused(tmp_path, "no episode_*.npz files")
    replay_refuses(tmp_path, tmp_path, capsys)
    refused(tmp_path / "episode_9.npz", "no such episode file")
    replay_refuses(tmp_path / "episode_9.npz", tmp_path, capsys)


def test_bad_file_is_a_value_error_for_callers_that_catch_those():
    assert issubclass(BadFile, ValueError)
