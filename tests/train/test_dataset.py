"""Dataset files: malformed lines are reported with their number; the append-only writer resumes."""

import json

import pytest
from click.testing import CliRunner

from tapa_train import augment, dataset, expert
from tapa_train.cli import main


@pytest.fixture
def samples():
    return list(expert.generate(list(augment.expand(80, seed=0))[:4], per_list=2, seed=0))


def test_round_trip(tmp_path, samples):
    path = tmp_path / "d.jsonl"
    assert dataset.write(path, samples) == len(samples)
    assert list(dataset.read(path)) == samples
    line = json.loads(path.read_text().splitlines()[0])
    assert {"instruction", "input", "output", "scene", "room", "source", "steps", "goal"} <= set(line)


def test_malformed_line_is_reported_with_its_number(tmp_path, samples):
    path = tmp_path / "d.jsonl"
    dataset.write(path, samples[:2])
    with open(path, "a") as f:
        f.write('{"key": "x", "instruction": 3}\n')
    with pytest.raises(dataset.DatasetError, match=r"d\.jsonl:3: not a valid sample"):
        list(dataset.read(path))
    errors: list[str] = []
    assert len(list(dataset.read(path, skip_bad=True, errors=errors))) == 2
    assert len(errors) == 1 and ":3:" in errors[0]
    # the CLI says the same and exits 1
    result = CliRunner().invoke(main, ["data", "filter", str(path), "--out", str(tmp_path / "out.jsonl")])
    assert result.exit_code == 1 and "d.jsonl:3" in result.output


def test_appender_resumes_and_cuts_a_torn_last_line(tmp_path, samples):
    path = tmp_path / "a.jsonl"
    with dataset.Appender(path) as out:
        out.append(samples[0])
        out.append(samples[1])
    with open(path, "ab") as f:  # a crash in the middle of a write
        f.write(b'{"key": "half')
    again = dataset.Appender(path)
    assert samples[0].key in again and samples[1].key in again and len(again.keys) == 2
    again.append(samples[2])
    again.close()
    assert [s.key for s in dataset.read(path)] == [s.key for s in samples[:3]]


def test_cli_expert_builds_dataset_and_card(tmp_path):
    result = CliRunner().invoke(
        main, ["data", "expert", "--total", "40", "--per-list", "2", "--out-dir", str(tmp_path), "--json"]
    )
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["samples"] > 40
    card = (tmp_path / "DATASET_CARD.md").read_text()
    assert "Per room type" in card and "Per instruction family" in card
    assert (tmp_path / "step_lengths.png").read_bytes()[:4] == b"\x89PNG"
