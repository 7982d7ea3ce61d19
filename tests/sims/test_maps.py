"""Worlds a user describes: sims.world.from_map and the map files of sims.maps."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sims.maps import MapFileError, load_map, read_map
from sims.world import from_map

ROOT = Path(__file__).resolve().parents[2]
SQUARE = [[2.0, 2.0], [3.0, 2.0], [3.0, 3.0], [2.0, 3.0]]


def _feature(kind, coordinates, **properties):
    return {"type": "Feature", "properties": properties,
            "geometry": {"type": kind, "coordinates": coordinates}}


def _write_json(tmp_path, features, name="map.json"):
    path = tmp_path / name
    path.write_text(json.dumps({"type": "FeatureCollection", "features": features}))
    return path


def test_from_map_centres_the_prior_on_the_landmarks_and_start():
    world = from_map([[1.0, 2.0], [4.0, -1.0]], [0.5, 0.0, 0.3], goal=[6.0, 0.0],
                     walls=[SQUARE], landmark_prior_stds=[0.5, 2.0],
                     robot_position_std=0.1, robot_heading_std=0.02, name="mine")
    np.testing.assert_array_equal(world.prior.mean, [0.5, 0.0, 0.3, 1.0, 2.0, 4.0, -1.0])
    np.testing.assert_array_equal(np.diag(world.prior.cov),
                                  np.square([0.1, 0.1, 0.02, 0.5, 0.5, 2.0, 2.0]))
    np.testing.assert_array_equal(world.true_state, world.prior.mean)
    np.testing.assert_array_equal(world.goal, [6.0, 0.0])
    assert world.name == "mine" and len(world.walls) == 1
    same = from_map([[1.0, 2.0]], [0.0, 0.0], landmark_prior_std=0.7)
    np.testing.assert_array_equal(same.true_pose, [0.0, 0.0, 0.0])
    np.testing.assert_allclose(np.diag(same.prior.cov)[3:], [0.49, 0.49])
    assert np.diag(same.prior.cov)[2] == math.radians(1.0) ** 2 and same.goal is None


@pytest.mark.parametrize("kwargs, message", [
    (dict(start=[2.5, 2.5, 0.0]), r"^start \[2.5, 2.5\] lies inside a wall"),
    (dict(goal=[2.5, 2.5]), r"^goal \[2.5, 2.5\] lies inside a wall"),
    (dict(walls=[[[0, 0], [1, 0]]]), "wall 0 must have at least 3 corners, got 2"),
    (dict(walls=[SQUARE, [[0, 0], [1, 1], [1, 0], [0, 1]]]),
     r"wall 1 is not a simple polygon \(Self-intersection"),
    (dict(landmark_prior_stds=[1.0]), r"one entry per landmark, shape \(2,\), got shape \(1,\)"),
    (dict(landmark_prior_stds=[1.0, 0.0]), r"landmark_prior_stds\[1\] must be a finite number"),
    (dict(landmark_prior_std=-1.0), "landmark_prior_std must be > 0"),
    (dict(start=[1.0]), "start must be a finite"),
    (dict(landmarks=[1.0, 2.0, 3.0]), r"landmarks must be a finite array of shape \(L, 2\)"),
])
def test_from_map_names_the_problem(kwargs, message):
    args = dict(landmarks=[[1.0, 2.0], [4.0, -1.0]], start=[0.0, 0.0, 0.0], walls=[SQUARE])
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        from_map(**args)


def test_a_csv_map_with_and_without_prior_stds(tmp_path):
    path = tmp_path / "landmarks.csv"
    path.write_text("x, y, prior_std\n1, 2, 0.5\n\n-3.5, 4e0, 1.5\n")
    data = read_map(path)
    np.testing.assert_array_equal(data.landmarks, [[1.0, 2.0], [-3.5, 4.0]])
    np.testing.assert_array_equal(data.prior_stds, [0.5, 1.5])
    assert data.walls == () and data.start is None
    path.write_text("y,x\n2,1\n")
    plain = read_map(path)
    np.testing.assert_array_equal(plain.landmarks, [[1.0, 2.0]])
    assert plain.prior_stds is None
    world = load_map(tmp_path / "landmarks.csv", start=[0.0, 0.0, 0.0])
    np.testing.assert_array_equal(world.landmarks, [[1.0, 2.0]])


@pytest.mark.parametrize("text, message", [
    ("x,z\n1,2\n", r"line 1: .*missing column 'y'"),
    ("x,y\n1,2\n3,north\n", r"line 3: y must be a number, got 'north'"),
    ("x,y\n1,2\n3\n", r"line 3: expected 2 cells \(x, y\), got 1"),
    ("x,y,prior_std\n1,2,-1\n", r"line 2: prior_std must be > 0"),
    ("x,y,colour\n1,2,red\n", r"line 1: unknown column 'colour'"),
    ("x,y\n1,nan\n", r"line 2: y must be a finite number"),
    ("", "empty file"),
])
def test_a_bad_csv_names_the_line(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(MapFileError, match=message):
        read_map(path)


def test_a_json_map_with_landmarks_walls_start_and_goal(tmp_path):
    ring = [*SQUARE, SQUARE[0]]
    path = _write_json(tmp_path, [
        _feature("Point", [0.0, 1.0], role="start", heading=0.5),
        _feature("Point", [5.0, 5.0], role="goal"),
        _feature("Point", [1.0, 4.0], prior_std=0.3),
        _feature("Point", [4.0, 1.0], prior_std=0.6),
        _feature("Polygon", [ring]),
    ])
    data = read_map(path)
    np.testing.assert_array_equal(data.landmarks, [[1.0, 4.0], [4.0, 1.0]])
    np.testing.assert_array_equal(data.prior_stds, [0.3, 0.6])
    np.testing.assert_array_equal(data.start, [0.0, 1.0, 0.5])
    np.testing.assert_array_equal(data.goal, [5.0, 5.0])
    np.testing.assert_array_equal(data.walls[0], SQUARE)  # the closing corner dropped
    world = load_map(path)
    np.testing.assert_array_equal(world.true_pose, [0.0, 1.0, 0.5])
    np.testing.assert_allclose(np.diag(world.prior.cov)[3:], np.square([0.3, 0.3, 0.6, 0.6]))
    assert len(world.walls) == 1


@pytest.mark.parametrize("features, message", [
    ([_feature("Polygon", [[[0, 0], [1, 0], [0, 0]]])], "feature 0: this wall must have at "
     "least 3 corners, got 2"),
    ([_feature("Point", [9, 9]), _feature("Polygon", [[[0, 0], [2, 2], [2, 0], [0, 2]]])],
     r"feature 1: this wall is not a simple polygon \(Self-intersection"),
    ([_feature("Point", [2.5, 2.5], role="start"), _feature("Point", [9, 9]),
      _feature("Polygon", [SQUARE])], r"start \[2.5, 2.5\] lies inside a wall"),
    ([_feature("Point", ["a", 1])], "feature 0: x must be a number, got 'a'"),
    ([_feature("LineString", [[0, 0], [1, 1]])], "feature 0: geometry type must be 'Point'"),
    ([_feature("Point", [1, 1], role="door")], "feature 0: role must be 'landmark'"),
    ([_feature("Point", [1, 1], prior_std=1.0), _feature("Point", [2, 1])],
     "landmark 1 has no prior_std while others do"),
    ([_feature("Point", [1, 1])], "no start"),
])
def test_a_bad_json_map_names_the_feature(tmp_path, features, message):
    path = _write_json(tmp_path, features)
    with pytest.raises(MapFileError, match=message):
        load_map(path)


def test_files_that_are_not_maps(tmp_path):
    with pytest.raises(MapFileError, match=r"nowhere.csv: no such map file"):
        read_map(tmp_path / "nowhere.csv")
    with pytest.raises(MapFileError, match=r"unknown map format '.txt'"):
        read_map(tmp_path / "map.txt")
    (tmp_path / "broken.json").write_text('{"type": "FeatureCollection",\n "features": [}')
    with pytest.raises(MapFileError, match=r"broken.json: line 2: not valid JSON"):
        read_map(tmp_path / "broken.json")
    (tmp_path / "other.json").write_text('{"type": "Feature"}')
    with pytest.raises(MapFileError, match="expected a GeoJSON FeatureCollection"):
        read_map(tmp_path / "other.json")


def test_the_shipped_office_map_has_its_start_and_goal_in_different_rooms():
    world = load_map(ROOT / "configs" / "maps" / "office.json")
    assert world.n_landmarks == 12 and len(world.walls) == 8
    # The rooms are split by the walls at x = 7 and x = 14.
    assert world.true_pose[0] < 7.0 < 14.0 < world.goal[0]
    # Every landmark lies just in front of a wall: within 0.5 m of one, outside all.
    from sims.costs.base import wall_distances

    assert not world.walls.contains(world.landmarks).any()
    assert np.all(wall_distances(world.landmarks, world.walls.segments) <= 0.5)


# ----------------------------------------------------------------------------------------------
# Careless files: each a one-line MapFileError that names the file and the line or feature
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("text, message", [
    ("x,y,x\n1,2,3\n", r"bad.csv: line 1: column 'x' is named twice"),
    ("X, y, x\n1,2,3\n", r"line 1: column 'x' is named twice"),
    ("x,y\n1,1e999\n", r"line 2: y must be a finite number"),
    ("x,y\n1,inf\n", r"line 2: y must be a finite number"),
    ("x,y\n1,\n", r"line 2: y must be a number, got ''"),
    ("x,y\ntrue,1\n", r"line 2: x must be a number, got 'true'"),
    ("x,y,prior_std\n1,2,0\n", r"line 2: prior_std must be > 0"),
    ("x,y,prior_std\n1,2,nan\n", r"line 2: prior_std must be a finite number"),
    ("\n\n  ,  \n", "empty file"),
    ("x,y\n" + "1," * 5000 + "\n", r"line 2: expected 2 cells \(x, y\), got 5001"),
])
def test_careless_csv_files(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(MapFileError, match=message) as info:
        read_map(path)
    assert "\n" not in str(info.value) and len(str(info.value)) < 400


def _doc(features):
    return {"type": "FeatureCollection", "features": features}


@pytest.mark.parametrize("document, message", [
    ('{"type": "FeatureCollection", "type": "FeatureCollection", "features": []}',
     r"the key 'type' twice"),
    ('{"type": "FeatureCollection", "features": [{"type": "Feature", "geometry": '
     '{"type": "Point", "coordinates": [1, 2], "coordinates": [3, 4]}}]}',
     r"the key 'coordinates' twice"),
    (_doc([_feature("Polygon", [5])]), r"feature 0: a Polygon's coordinates must be a list of "
     r"rings, each a list of \[x, y\], got \[5\]"),
    (_doc([_feature("Polygon", 5)]), r"feature 0: a Polygon's coordinates must be a list"),
    (_doc([_feature("Polygon", [[5, 6, 7]])]), r"feature 0: expected a position \[x, y\], got 5"),
    (_doc([_feature("Polygon", [[]])]), r"feature 0: this wall must be a list of \[x, y\]"),
    (_doc([_feature("Point", [0, 0], role="start"), _feature("Point", [1, 0], role="start")]),
     r"feature 1: a second Point with role 'start' \(feature 0 is one\)"),
    (_doc([_feature("Point", [0, 0], role="goal"), _feature("Point", [1, 1]),
           _feature("Point", [1, 0], role="goal")]),
     r"feature 2: a second Point with role 'goal' \(feature 0 is one\)"),
    (_doc([_feature("Point", [10**400, 0])]), r"feature 0: x must be a number"),
    (_doc([_feature("Point", [None, 0])]), r"feature 0: x must be a number, got None"),
    (_doc([_feature("Point", [{"a": 1}, 0])]), r"feature 0: x must be a number"),
    (_doc([_feature("Point", [True, 0])]), r"feature 0: x must be a number, got True"),
    (_doc([_feature("Point", [1, 1], role=["start"])]), r"feature 0: role must be"),
    (_doc([_feature("Point", [1, 1], heading="north", role="start")]),
     r"feature 0: heading must be a number"),
    (_doc([{"type": "Feature", "geometry": {"type": "Point", "coordinates": [1, 1]},
            "properties": [1]}]), r"feature 0: 'properties' must be an object"),
    (_doc([_feature("Point", list(range(10**4)))]), None),  # extra coordinates: x, y are read
    ('{"type": "FeatureCollection", "features": {}}', r"'features' must be a list"),
    ("[" * 100_000 + "]" * 100_000, r"JSON nested too deeply"),
    ('{"a": ' * 100_000 + "1" + "}" * 100_000, r"JSON nested too deeply"),
    ("", r"line 1: not valid JSON"),
    ("NaN", r"expected a GeoJSON FeatureCollection"),
])
def test_careless_json_files(tmp_path, document, message):
    path = tmp_path / "bad.json"
    path.write_text(document if isinstance(document, str) else json.dumps(document))
    if message is None:
        assert read_map(path).landmarks.shape[1] == 2
        return
    with pytest.raises(MapFileError, match=message) as info:
        read_map(path)
    assert str(info.value).startswith(str(path)) and "\n" not in str(info.value)
    assert len(str(info.value)) < 400


def test_a_map_path_that_is_no_regular_file_is_refused_without_reading_it(tmp_path,
                                                                          monkeypatch):
    import os

    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)  # opened without a writer, a blocking read would wait for ever
    with pytest.raises(MapFileError, match=r"pipe.csv: not a regular file"):
        read_map(fifo)
    (tmp_path / "folder.json").mkdir()
    with pytest.raises(MapFileError, match=r"folder.json: is a directory"):
        read_map(tmp_path / "folder.json")
    # /dev/zero has no end; a link named like a map leads to it.
    (tmp_path / "zero.csv").symlink_to("/dev/zero")
    with pytest.raises(MapFileError, match=r"zero.csv: not a regular file"):
        read_map(tmp_path / "zero.csv")
    # A regular file beyond the size limit is refused after reading just past the limit.
    import sims.maps

    monkeypatch.setattr(sims.maps, "MAX_MAP_BYTES", 1000)
    big = tmp_path / "big.csv"
    big.write_text("x,y\n" + "1,2\n" * 1000)
    with pytest.raises(MapFileError, match=r"big.csv: larger than .* the most a map file may "
                       r"hold"):
        read_map(big)
    (tmp_path / "latin1.csv").write_bytes("x,y\n1,2 \xe9\n".encode("latin-1"))
    with pytest.raises(MapFileError, match=r"latin1.csv: not UTF-8 text \(byte 8"):
        read_map(tmp_path / "latin1.csv")


def test_a_map_records_where_each_part_is(tmp_path):
    path = _write_json(tmp_path, [
        _feature("Point", [0.0, 1.0], role="start"), _feature("Point", [1.0, 4.0]),
        _feature("Polygon", [SQUARE]), _feature("Point", [4.0, 1.0]),
        _feature("Point", [5.0, 5.0], role="goal"),
    ])
    data = read_map(path)
    assert data.landmark_origins == ("feature 1", "feature 3")
    assert data.wall_origins == ("feature 2",)
    assert (data.start_origin, data.goal_origin) == ("feature 0", "feature 4")
    csv_path = tmp_path / "m.csv"
    csv_path.write_text("x,y\n\n1,2\n3,4\n")
    assert read_map(csv_path).landmark_origins == ("line 3", "line 4")


# ----------------------------------------------------------------------------------------------
# Fuzz: whatever a map file holds, it is read or refused with one line naming the file
# ----------------------------------------------------------------------------------------------
_numbers = st.one_of(st.integers(min_value=-10**30, max_value=10**30),
                     st.floats(allow_nan=False, allow_infinity=False), st.sampled_from([
                         0, -1, 1e-300, 1e300, 10**400]))
_json_values = st.recursive(
    st.one_of(st.none(), st.booleans(), _numbers, st.text(max_size=6),
              st.sampled_from(["Point", "Polygon", "start", "goal", "landmark", "Feature",
                               "FeatureCollection"])),
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.sampled_from(
        ["type", "geometry", "coordinates", "properties", "role", "heading", "prior_std",
         "features"]), inner, max_size=4)), max_leaves=12)


@st.composite
def _geojson(draw):
    def feature():
        kind = draw(st.sampled_from(["Point", "Polygon", "LineString", None]))
        coordinates = draw(st.one_of(_json_values, st.lists(_numbers, min_size=2, max_size=3),
                                     st.lists(st.lists(st.lists(_numbers, min_size=2,
                                                                max_size=2), max_size=5),
                                              max_size=2)))
        props = draw(st.one_of(st.none(), st.dictionaries(st.sampled_from(
            ["role", "heading", "prior_std"]), _json_values, max_size=3)))
        return {"type": "Feature", "geometry": {"type": kind, "coordinates": coordinates},
                "properties": props}

    features = [feature() for _ in range(draw(st.integers(0, 4)))]
    return draw(st.sampled_from([{"type": "FeatureCollection", "features": features},
                                 features, draw(_json_values)]))


def _one_line_or_read(path):
    try:
        data = read_map(path)
    except MapFileError as err:
        message = str(err)
        assert message.startswith(str(path)) and "\n" not in message, message
        assert len(message) < 600, message
        return
    assert data.landmarks.ndim == 2 and data.landmarks.shape[1] == 2
    assert np.all(np.isfinite(data.landmarks))


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(document=_geojson())
def test_any_json_document_is_read_or_refused_on_one_line(tmp_path, document):
    path = tmp_path / "fuzz.json"
    path.write_text(json.dumps(document))
    _one_line_or_read(path)


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(text=st.lists(st.lists(st.one_of(
    st.sampled_from(["x", "y", "prior_std", "X", " x ", "", "nan", "inf", "-1", "0", "1e999",
                     "1_0", "true", '"1"', "Ω", "0x10"]),
    _numbers.map(str), st.text(max_size=4)), max_size=4), max_size=6))
def test_any_csv_text_is_read_or_refused_on_one_line(tmp_path, text):
    path = tmp_path / "fuzz.csv"
    path.write_text("\n".join(",".join(row) for row in text), encoding="utf-8")
    _one_line_or_read(path)


def test_a_reader_told_how_many_landmarks_fit_stops_at_the_first_beyond(tmp_path):
    path = tmp_path / "many.csv"
    path.write_text("x,y\n" + "1,2\n" * 10 + "oops\n")
    with pytest.raises(MapFileError, match=r"many.csv: line 7: more than 5 landmarks, the most "
                       r"allowed \(max_landmarks\)$"):
        read_map(path, max_landmarks=5)
    json_path = _write_json(tmp_path, [_feature("Point", [i, 0]) for i in range(4)])
    with pytest.raises(MapFileError, match=r"feature 3: more than 3 landmarks"):
        read_map(json_path, max_landmarks=3)
    assert read_map(json_path, max_landmarks=4).landmarks.shape == (4, 2)
