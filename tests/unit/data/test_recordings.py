"""Recordings (Velodyne pcap, ROS 1 / ROS 2 bags, KITTI sequences), sensor presets, and the
inspect command, on the real scans of ``../shared/real/``."""

import shutil

import numpy as np
import pytest

from mpo_lightning.data import SENSORS, ScanError, load_scan, read_sequence, to_panorama
from mpo_lightning.data.inputs import scan_panorama
from mpo_lightning.data.inspect import isolated_holes
from mpo_lightning.data.recordings import write_bag
from mpo_lightning.inspect import main as inspect_main
from tests.conftest import SHARED, real_file
from tests.helpers import FIXTURES

REAL = SHARED / "real"


@pytest.fixture(scope="module")
def rotations():
    return list(read_sequence(real_file("hdl32e_road.pcap")))


def test_pcap_yields_whole_rotations_with_rings(rotations):
    recording = read_sequence(real_file("hdl32e_road.pcap"))
    assert len(list(recording)) == recording.n_rotations >= 4
    assert recording.n_partial == 1  # the capture ends mid-turn: 29,792 returns, dropped
    for scan in rotations:
        assert len(scan.points) > 40_000
        assert sorted(np.unique(scan.rows)) == list(range(32))
        assert scan.intensity_scale == 255 and scan.columns is not None
    stamps = [s.timestamp for s in rotations]
    assert all(0.05 < b - a < 0.15 for a, b in zip(stamps, stamps[1:]))  # ~11.7 Hz
    # ring 0 is the lowest laser: the top row's points look up
    scan = rotations[0]
    el = np.degrees(np.arcsin(scan.points[:, 2] / np.linalg.norm(scan.points[:, :3], axis=1)))
    assert np.median(el[scan.rows == 0]) > 9 and np.median(el[scan.rows == 31]) < -29
    kept = list(read_sequence(real_file("hdl32e_road.pcap"), every_n=2))
    assert [s.timestamp for s in kept] == stamps[::2]


def _data_packets(data: bytearray):
    """(record header offset, payload offset) of each Velodyne data packet of a classic pcap."""
    import struct

    off, found = 24, []
    while off + 16 <= len(data):
        incl = struct.unpack_from("<I", data, off + 8)[0]
        if incl == 42 + 1206:
            found.append((off, off + 16 + 42))
        off += 16 + incl
    return found


def _same_turns(path):
    import velodyne_decoder as vd

    from mpo_lightning.data import hdl32e_pcap

    ours, theirs = list(hdl32e_pcap.read_turns(path)), list(vd.read_pcap(str(path)))
    assert len(ours) == len(theirs)
    for (mine, a), (its, b) in zip(ours, theirs):
        assert mine.host == pytest.approx(its.host, abs=1e-6) and a.shape == b.shape
        np.testing.assert_allclose(a[:, :3], b[:, :3], atol=2e-4)  # float32 sin / cos tables
        np.testing.assert_allclose(a[:, 4], b[:, 4], atol=1e-6)  # time in the turn
        np.testing.assert_array_equal(a[:, [3, 5, 6, 7]], b[:, [3, 5, 6, 7]])
    return ours


def test_the_numpy_hdl32e_reader_gives_velodyne_decoders_points(tmp_path):
    """The fast path decodes what velodyne-decoder decodes, turn for turn and point for point:
    on the real pcap, on one with mangled firing blocks, and on one with a gap in time."""
    from mpo_lightning.data import hdl32e_pcap

    path = real_file("hdl32e_road.pcap")
    assert hdl32e_pcap.probe(path) is None
    assert len(_same_turns(path)) == 6
    data = bytearray(path.read_bytes())
    packets = _data_packets(data)
    for _, payload in packets[100:110]:  # block 5's flag wrong: the rest of the packet is dropped
        data[payload + 500:payload + 502] = b"\0\0"
    for header, _ in packets[400:]:  # 1 s of nothing after packet 400: a turn ends early
        sec = int.from_bytes(data[header:header + 4], "little")
        data[header:header + 4] = (sec + 1).to_bytes(4, "little")
    odd = tmp_path / "odd.pcap"
    odd.write_bytes(bytes(data))
    assert len(_same_turns(odd)) == 7
    mixed = bytearray(data)  # another sensor's packets after the first turns: refused
    for _, payload in packets[500:]:
        mixed[payload + 1205] = 0x22  # VLP-16
    (tmp_path / "mixed.pcap").write_bytes(bytes(mixed))
    with pytest.raises(ScanError, match="mixed.pcap: cannot decode.*not HDL-32E single-return"):
        list(read_sequence(tmp_path / "mixed.pcap"))
    for _, payload in packets:  # the last return instead of the strongest
        data[payload + 1204] = 0x38
    last = tmp_path / "last.pcap"
    last.write_bytes(bytes(data))
    assert (_same_turns(last)[0][1][:, 7] == 2).all()
    for _, payload in packets:  # dual returns: velodyne-decoder's, said as such
        data[payload + 1204] = 0x39
    dual = tmp_path / "dual.pcap"
    dual.write_bytes(bytes(data))
    assert "dual returns" in hdl32e_pcap.probe(dual)
    scan = next(iter(read_sequence(dual)))
    assert "velodyne-decoder decoder" in scan.format
    assert "NumPy" in next(iter(read_sequence(path))).format


def test_a_pcap_without_velodyne_packets_is_refused(tmp_path):
    import dpkt

    path = tmp_path / "dns.pcap"
    with open(path, "wb") as f:
        writer = dpkt.pcap.Writer(f)
        udp = dpkt.udp.UDP(sport=53, dport=53, data=b"\0" * 40)
        udp.ulen = len(udp)
        ip = dpkt.ip.IP(src=b"\x0a\0\0\x01", dst=b"\x0a\0\0\x02", p=17, data=udp)
        writer.writepkt(dpkt.ethernet.Ethernet(data=ip, type=0x0800), ts=1.0)
    with pytest.raises(ScanError, match="dns.pcap: no Velodyne packets"):
        list(read_sequence(path))
    (tmp_path / "junk.pcap").write_bytes(b"not a pcap at all" * 10)
    with pytest.raises(ScanError, match="junk.pcap: cannot decode as Velodyne packets"):
        list(read_sequence(tmp_path / "junk.pcap"))


def test_nuscenes_rows_from_its_ring_leave_fewer_isolated_holes_than_elevation_binning():
    """On the sensor's own grid (32 rings x 1,084 firings), the ring and firing leave only the
    holes the scene made; binning by each point's elevation and azimuth adds one-pixel holes."""
    from dataclasses import replace

    path = real_file("nuscenes_n015_lidar_top.pcd.bin")
    scan = load_scan(path)
    by_ring = scan_panorama(scan, SENSORS["hdl32e"], path, full_grid=True)[0]
    elevation = replace(SENSORS["hdl32e"], rows="elevation")
    by_elevation = scan_panorama(scan, elevation, path, full_grid=True)[0]
    assert by_ring.shape == by_elevation.shape == (32, 1084)
    holes_ring, holes_elev = isolated_holes(by_ring).mean(), isolated_holes(by_elevation).mean()
    assert holes_ring < 0.7 * holes_elev  # measured 1.12 % vs 2.05 %
    assert (by_ring == 0).mean() < (by_elevation == 0).mean() - 0.05  # 15.0 % vs 23.1 % empty
    # the empty pixels left are the returns closer than min_range (the car itself): 15.0 %
    near = np.linalg.norm(scan.points[:, :3], axis=1) < SENSORS["hdl32e"].min_range
    assert abs((by_ring == 0).mean() - near.mean()) < 0.005


@pytest.mark.parametrize("where", ["drive.bag", "ros2_sqlite", "ros2_mcap"])
def test_bags_written_with_rosbags_read_back_to_the_same_points(tmp_path, rotations, where):
    nuscenes = load_scan(real_file("nuscenes_n015_lidar_top.pcd.bin"))
    nuscenes.timestamp = rotations[1].timestamp + 0.1  # a bag is read in time order
    scans = [*rotations[:2], nuscenes]
    storage = "mcap" if where.endswith("mcap") else "sqlite3"
    bag = write_bag(tmp_path / where, scans, storage=storage)
    paths = [bag]
    if bag.is_dir():  # a ROS 2 bag: its folder, and its storage file alone
        paths.append(next(p for p in bag.iterdir() if p.suffix in (".db3", ".mcap")))
    for path in paths:
        recording = read_sequence(path)
        back = list(recording)
        assert recording.topic == "/velodyne_points" and len(back) == 3
        for a, b in zip(scans, back):
            np.testing.assert_array_equal(a.points, b.points)
            np.testing.assert_array_equal(a.rows, b.rows)
            assert abs(a.timestamp - b.timestamp) < 1e-6
        assert "intensity" in back[0].format and "ring" in back[0].ring


def _bag_with(tmp_path, topics: dict):
    """A ROS 1 bag with one message on each topic (msgtype -> message)."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    path = tmp_path / "mixed.bag"
    with Writer(path) as writer:
        for topic, (msgtype, msg) in topics.items():
            conn = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(conn, 1_000_000_000, store.serialize_ros1(msg, msgtype))
    return path, store


def test_a_bag_without_point_clouds_is_refused_listing_its_topics(tmp_path):
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    text = store.types["std_msgs/msg/String"](data="hello")
    path, _ = _bag_with(tmp_path, {"/chatter": ("std_msgs/msg/String", text)})
    with pytest.raises(ScanError, match=r"mixed.bag: no sensor_msgs/msg/PointCloud2 topic "
                                        r"\(topics: /chatter \[std_msgs/msg/String\]\)"):
        list(read_sequence(path))
    with pytest.raises(ScanError, match=r"mixed.bag: topic '/chatter' is a std_msgs/msg/String, "
                                        "not a sensor_msgs/msg/PointCloud2"):
        list(read_sequence(path, topic="/chatter"))
    with pytest.raises(ScanError, match=r"mixed.bag: no topic '/velodyne'"):
        list(read_sequence(path, topic="/velodyne"))


def test_two_cloud_topics_need_a_topic_and_a_bad_message_is_skipped_and_counted(tmp_path, rotations,
                                                                             caplog):
    bag = write_bag(tmp_path / "one.bag", rotations[:3])
    good = list(read_sequence(bag))
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        conn = reader.connections[0]
        msgs = [reader.deserialize(raw, conn.msgtype) for _, _, raw in reader.messages()]
    no_xyz = msgs[1]
    no_xyz.fields = [f for f in no_xyz.fields if f.name != "z"]
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    path = tmp_path / "two.bag"
    with Writer(path) as writer:
        a = writer.add_connection("/velodyne_points", conn.msgtype, typestore=store)
        b = writer.add_connection("/other_points", conn.msgtype, typestore=store)
        for i, msg in enumerate(msgs):
            writer.write(a, (i + 1) * 100_000_000, store.serialize_ros1(msg, conn.msgtype))
        writer.write(b, 1, store.serialize_ros1(msgs[0], conn.msgtype))
    with pytest.raises(ScanError, match=r"two.bag: 2 point-cloud topics .*choose one with topic="):
        list(read_sequence(path))
    recording = read_sequence(path, topic="/velodyne_points")
    with caplog.at_level("WARNING"):
        back = list(recording)
    assert len(back) == 2 and recording.n_skipped == 1
    assert "without x/y/z" in recording.first_error
    assert "skipped 1 unreadable message" in caplog.text and "two.bag" in caplog.text
    np.testing.assert_array_equal(back[1].points, good[2].points)


def test_kitti_sequence_folder_reads_in_order_with_its_times(tmp_path):
    kitti = real_file("kitti_seq00_000000.bin")
    velodyne = tmp_path / "sequences" / "00" / "velodyne"
    velodyne.mkdir(parents=True)
    for i in range(3):
        shutil.copy(kitti, velodyne / f"{i:06d}.bin")
    (velodyne.parent / "times.txt").write_text("0.0\n0.1036\n0.2072\n")
    scans = list(read_sequence(velodyne.parent))
    assert [s.timestamp for s in scans] == [0.0, 0.1036, 0.2072]
    assert all(len(s.points) == 124_668 and s.intensity_scale == 1.0 for s in scans)


def test_sensor_presets_resample_to_the_model_input():
    kitti = load_scan(real_file("kitti_seq00_000000.bin"))
    as_32 = to_panorama(kitti.points)  # the HDL-32E's field of view: rows above +2 deg stay empty
    as_64 = to_panorama(kitti.points, sensor=SENSORS["hdl64e"])
    assert as_32.shape == as_64.shape == (2, 32, 384)
    assert (as_32[0, :6] == 0).mean() > 0.9
    assert (as_64[0] == 0).mean() < 0.5 * (as_32[0] == 0).mean()
    vlp16 = SENSORS["vlp16"]
    assert vlp16.n_rings == 16 and vlp16.grid_rows == 16
    assert to_panorama(kitti.points, sensor=vlp16).shape == (2, 32, 384)
    vlp32c = SENSORS["vlp32c"]  # uneven beams: every point goes to its nearest beam's row
    el = np.radians(np.array(vlp32c.beams) + 0.1)
    pts = np.stack([10 * np.cos(el), np.zeros(32), 10 * np.sin(el), np.full(32, 50)], 1)
    grid = __import__("mpo_lightning.data.projection", fromlist=["to_grid"]).to_grid(pts, vlp32c)
    assert ((grid[0] > 0).sum(axis=1) == 1).all()


def test_sensor_from_config_and_refusals():
    from mpo_lightning.core.errors import ConfigError
    from mpo_lightning.data.sensors import make_sensor
    from mpo_lightning.runs.config import compose_train

    cfg = compose_train(["sensor=hdl64e", "sensor.max_range=80"])
    sensor = make_sensor(cfg.data.sensor)
    assert sensor.name == "hdl64e" and sensor.n_rings == 64 and sensor.max_range == 80
    assert make_sensor(compose_train(["data.sensor=os1-128"]).data.sensor).n_rings == 128
    assert make_sensor(compose_train([]).data.sensor) == SENSORS["hdl32e"]
    with pytest.raises(ConfigError, match="sensor='hdl33e': no such preset"):
        make_sensor("hdl33e")
    with pytest.raises(ConfigError, match="sensor.rows='rings'"):
        make_sensor({"preset": "vlp16", "rows": "rings"})


def test_rows_mode_ring_refuses_a_scan_without_one_and_elevation_ignores_it(tmp_path):
    from dataclasses import replace

    kitti = real_file("kitti_seq00_000000.bin")
    with pytest.raises(ScanError, match="kitti_seq00_000000.bin: no ring field, but sensor.rows=ring"):
        scan_panorama(load_scan(kitti), replace(SENSORS["hdl32e"], rows="ring"), kitti)
    path = real_file("nuscenes_n015_lidar_top.pcd.bin")
    scan = load_scan(path)
    by_elevation = scan_panorama(scan, replace(SENSORS["hdl32e"], rows="elevation", n_columns=1084), path)
    np.testing.assert_array_equal(by_elevation, to_panorama(scan.points, replace(SENSORS["hdl32e"],
                                                                                 n_columns=1084)))


def test_the_reflectance_picture_is_white_at_a_bright_sensor_s_returns_not_clipped_at_a_dim_one_s():
    from mpo_lightning.data.inspect import reflectance_white

    pano = np.zeros((2, 32, 384), np.float32)
    pano[0, :16] = 0.2  # returns on the upper half only: the empty rest must not count
    pano[1, :16] = np.linspace(0.0, 0.1, 16 * 384).reshape(16, 384)
    assert reflectance_white(pano) == 0.3  # an HDL-32E's dim returns: the fixed white
    pano[1, :16] = np.linspace(0.2, 0.8, 16 * 384).reshape(16, 384)  # KITTI's bright ones
    assert reflectance_white(pano) == pytest.approx(np.percentile(pano[1, :16], 99))
    assert reflectance_white(np.zeros((2, 32, 384))) == 0.3  # no return at all


@pytest.mark.parametrize("name", sorted(p.name for p in REAL.glob("*") if p.suffix != ".md")
                         or ["missing"])
def test_inspect_runs_on_every_real_file(tmp_path, capsys, name):
    path = real_file(name)
    out = tmp_path / "picture.png"
    assert inspect_main([str(path), "--out", str(out), "--compare", "urban"]) == 0
    text = capsys.readouterr().out
    assert "read as:" in text and out.stat().st_size > 5_000
    if path.suffix in (".pcap", ".bin", ".pcd"):
        assert "isolated holes" in text and "intensity:" in text and "sensor:" in text
    if path.suffix == ".pcap":
        assert "rotations:                5" in text and "Hz" in text


def test_inspect_on_a_bag(tmp_path, capsys, rotations):
    bag = write_bag(tmp_path / "drive.bag", rotations[:3])
    assert inspect_main([str(bag), "--index", "2"]) == 0
    text = capsys.readouterr().out
    assert "ROS 1 bag, topic /velodyne_points" in text and "rotation 2" in text
    assert "rows from ring" in text


@pytest.mark.e2e
def test_a_dataset_of_bags_ingests_and_trains_a_two_fold_sweep(tmp_path, rotations):
    """One bag per drive, one folder per category: every 2nd rotation becomes a scan."""
    import json

    from mpo_lightning import CATEGORIES
    from mpo_lightning.data import load_cache
    from tests.helpers import NO_TEST_FIGURES, run_train

    root = tmp_path / "drives"
    for c, category in enumerate(CATEGORIES):
        (root / category).mkdir(parents=True)
        for s in range(3):
            turn = np.radians(60 * c + 7 * s)  # each drive its own heading
            rot = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]], np.float32)
            drive = []
            for scan in rotations[:3]:
                points = scan.points.copy()
                points[:, :2] = points[:, :2] @ rot.T
                drive.append((points, scan.ring_ids))
            write_bag(root / category / f"drive{s}.bag", drive)
    r = run_train("fold=0,1", "data=mpo_sparse", f"data.root={root}", "data.every_n=2",
                  *NO_TEST_FIGURES, cache_dir=tmp_path / "cache",
                  output_root=tmp_path, multirun=True, timeout=400)
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    out = r.stdout + r.stderr
    assert "36 scans read as: ROS 1 bag: PointCloud2" in out and "rows from ring" in out
    for fold in (0, 1):
        metrics = json.loads((tmp_path / "default/vgg/depth" / f"fold={fold}" / "metrics.json").read_text())
        assert metrics["n_test"] == 12  # 2 of the 3 rotations of drive <fold>, 6 categories
    cache = load_cache(next((tmp_path / "cache").glob("drives-*")))
    assert len(cache.source) == 36 and {s.rsplit("#", 1)[1] for s in cache.source} == {"0", "2"}
    assert set(cache.set.tolist()) == {0, 1, 2}


def test_predict_reads_recordings_one_row_per_rotation(tmp_path, rotations):
    import csv

    from mpo_lightning import CATEGORIES
    from mpo_lightning.predict import predict

    ckpt = FIXTURES / "vgg_w0.0625_e9bf703.ckpt"
    drives = tmp_path / "drives"
    drives.mkdir()
    write_bag(drives / "a.bag", rotations[:3])
    shutil.copy(real_file("hdl32e_road.pcap"), drives / "b.pcap")
    out = tmp_path / "p.csv"
    rows = predict([f"ckpt={ckpt}", f"input={drives}", f"out={out}", "batch_size=2", "every_n=2"])
    names = [r["file"] for r in rows]
    assert names == [f"{drives / 'a.bag'}#0", f"{drives / 'a.bag'}#2",
                     f"{drives / 'b.pcap'}#0", f"{drives / 'b.pcap'}#2", f"{drives / 'b.pcap'}#4"]
    with open(out) as f:
        table = list(csv.DictReader(f))
    assert [r["file"] for r in table] == names
    assert all(abs(sum(float(v) for k, v in r.items() if k.startswith("p_")) - 1) < 1e-3 for r in table)
    # along the drive: each rotation's time, the smoothed category, one timeline per recording
    rows = predict([f"ckpt={ckpt}", f"input={drives}", f"out={out}", "smooth=hmm", "every_n=2"])
    pcap = [r for r in rows if "b.pcap" in r["file"]]
    times = [float(r["time"]) for r in pcap]
    assert times == sorted(times) and 0.15 < times[1] - times[0] < 0.25  # every 2nd of 10 Hz
    assert all(r["category_smoothed"] in CATEGORIES for r in rows)
    for name in ("a_bag", "b_pcap"):
        assert (tmp_path / f"p_{name}_timeline.png").stat().st_size > 5000


def test_predict_over_a_broken_recording_raises_its_own_error_naming_the_file(tmp_path):
    """The rotations are read in a worker process; what stops it there comes back as itself
    (one line naming the file), not re-typed by the DataLoader, and no CSV is written."""

    from mpo_lightning.predict import predict

    ckpt = FIXTURES / "vgg_w0.0625_e9bf703.ckpt"
    data = real_file("hdl32e_road.pcap").read_bytes()
    broken = tmp_path / "other_sensor.pcap"
    # the third data packet claims another product id: refused after two good packets
    packet = 24 + 16 + 42  # the first record's payload
    step = 16 + 42 + 1206
    body = bytearray(data)
    body[packet + 2 * step + 1205] = 0x28
    broken.write_bytes(bytes(body))
    refusal = rf"^{broken}: cannot decode as Velodyne packets .*not HDL-32E"
    with pytest.raises(ScanError, match=refusal) as err:
        predict([f"ckpt={ckpt}", f"input={broken}", f"out={tmp_path / 'p.csv'}"])
    assert "\n" not in str(err.value) and not (tmp_path / "p.csv").exists()


def test_intensity_scale_key_is_checked_where_it_is_set():
    from mpo_lightning.core.errors import ConfigError
    from mpo_lightning.data.datamodule import MPODataModule
    from mpo_lightning.data.io import check_intensity_scale

    assert check_intensity_scale("auto") == "auto" and check_intensity_scale("255") == 255.0
    for bad in ("bright", 0, -1):
        with pytest.raises(ConfigError, match=r"data.intensity_scale="):
            MPODataModule(intensity_scale=bad)
