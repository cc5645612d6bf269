"""predict's confidence and ood columns, abstain=, and what an abstention does downstream (the
labels summary, the smoothing along a drive, the drafted spans)."""

import csv

import numpy as np
import pytest

import mpo_lightning as mpo
from mpo_lightning.api.rows import score_lines
from mpo_lightning.core.errors import ConfigError
from mpo_lightning.predict import predict
from mpo_lightning.viz.timeline import UNKNOWN, ema_filter, hmm_filter, ood_score
from tests.conftest import real_file
from tests.helpers import FIXTURE

PLACES = {"hdl32e_indoor.pcd": "parking_in", "nuscenes_n015_lidar_top.pcd.bin": "urban",
          "kitti_seq00_000000.bin": "residential"}


def test_ood_is_the_normalised_entropy():
    assert ood_score(np.array([[1.0, 0, 0, 0]]))[0] == pytest.approx(0.0, abs=1e-9)
    assert ood_score(np.full((1, 6), 1 / 6))[0] == pytest.approx(1.0)
    sharp, flat = ood_score(np.array([[0.9, 0.05, 0.05], [0.5, 0.3, 0.2]]))
    assert 0 < sharp < flat < 1


def test_an_abstained_scan_adds_no_evidence_along_a_drive():
    probs = np.array([[0.9, 0.1], [0.9, 0.1], [0.05, 0.95], [0.9, 0.1]])
    trusted = np.array([True, True, False, True])
    hmm_all, hmm_kept = hmm_filter(probs, 0.9), hmm_filter(probs, 0.9, trusted)
    assert hmm_kept[2, 0] > hmm_kept[1, 0] * 0.85 > hmm_all[2, 0]  # only the transition moved it
    carry = hmm_filter(probs[:2], 0.9)[-1]
    expected = np.array([[0.9, 0.1], [0.1, 0.9]]).T @ carry
    np.testing.assert_allclose(hmm_kept[2], expected / expected.sum())
    ema = ema_filter(probs, 0.5, trusted)
    np.testing.assert_allclose(ema[2], ema[1])  # the average holds over the abstained scan


@pytest.fixture
def labels(tmp_path):
    path = tmp_path / "labels.csv"
    path.write_text("file,category\n" + "".join(f"{real_file(f)},{c}\n" for f, c in PLACES.items()))
    return path


def test_rows_carry_confidence_and_ood_and_abstain_answers_unknown(labels):
    model = mpo.load_model(FIXTURE, precision="32")
    rows = model.predict_many(labels=labels)
    for r in rows:
        p = np.array([r[f"p_{c}"] for c in model.classes])
        assert r["confidence"] == pytest.approx(p.max(), abs=1e-6)
        assert r["ood"] == pytest.approx(float(ood_score(p[None])[0]), abs=1e-5)
        assert list(r)[:4] == ["file", "category", "label", "correct"] and r["correct"] in (0, 1)
    cut = float(np.median([r["ood"] for r in rows]))
    held = model.predict_many(labels=labels, abstain=cut)
    for r, h in zip(rows, held):
        unsure = r["ood"] > cut
        assert h["category"] == (UNKNOWN if unsure else r["category"])
        assert h["correct"] == ("" if unsure else r["correct"])
        assert h["p_urban"] == r["p_urban"]  # the probabilities stay
    n_unknown = sum(h["category"] == UNKNOWN for h in held)
    assert 0 < n_unknown < len(held)
    summary = score_lines(held, model.classes)[0]
    right = sum(h["correct"] == 1 for h in held)
    assert (f"accuracy {right}/3" in summary
            and f"right {right}, wrong {3 - n_unknown - right}, abstained {n_unknown} (unknown)" in summary)
    assert all(h["category"] != UNKNOWN for h in model.predict_many(labels=labels, abstain=1.0))


def test_the_command_takes_abstain_and_refuses_a_bad_one(labels, tmp_path, capsys):
    out = tmp_path / "p.csv"
    rows = predict([f"ckpt={FIXTURE}", f"labels={labels}", f"out={out}", "abstain=0", "precision=32"])
    assert all(r["category"] == UNKNOWN for r in rows)  # every scan has some entropy
    with open(out, newline="") as fh:
        written = list(csv.DictReader(fh))
    assert [r["category"] for r in written] == [UNKNOWN] * 3 and "ood" in written[0]
    assert "abstained 3 (unknown)" in capsys.readouterr().out
    for bad in ("1.5", "sure"):
        with pytest.raises(ConfigError, match=f"abstain='{bad}': none, or an ood threshold"):
            predict([f"ckpt={FIXTURE}", f"labels={labels}", f"out={tmp_path / 'q.csv'}", f"abstain={bad}"])
    assert not (tmp_path / "q.csv").exists()


def test_no_span_is_drafted_where_the_model_abstained(tmp_path):
    from mpo_lightning.draft_spans import write_draft

    predictions = tmp_path / "p.csv"
    rec = tmp_path / "drive.pcap"
    rec.write_bytes(b"")  # the recording need only exist: its rows are what is read
    rows = ["file,time,category"] + [f"{rec}#{k},{k * 1.0:.1f},{c}" for k, c in
                                     enumerate(["urban"] * 8 + [UNKNOWN] * 8 + ["forest"] * 8)]
    predictions.write_text("\n".join(rows) + "\n")
    spans = write_draft(predictions, tmp_path / "spans.csv", min_s=2.0)
    assert [s[3] for s in spans] == ["urban", "forest"]
