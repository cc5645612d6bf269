"""The one command-line grammar (core.cli.parse_options) every command but train uses."""

from pathlib import Path

import pytest

from mpo_lightning.core.cli import Option, parse_key_values, parse_options, split_overrides
from mpo_lightning.core.errors import ConfigError

OPTIONS = [
    Option("table", help="which", choices=("table3", "unimodal"), positional=True),
    Option("paths", [], "more", positional=True, nargs="+"),
    Option("quick", False, "small", bool),
    Option("outputs", Path("outputs"), "where", Path),
    Option("only", [], "some", list, ("a", "b", "c")),
    Option("data_root", None, "a folder"),
    Option("scans", 20, "how many", int),
]


def parse(*argv):
    return parse_options(list(argv), OPTIONS, "tool")


def test_key_value_and_long_option_spellings_give_the_same_arguments():
    canonical = parse("table3", "quick=true", "outputs=o", "only=a,c", "data_root=r", "scans=3")
    spelled = parse("table3", "--quick", "--outputs", "o", "--only", "a", "c", "--data-root", "r",
                    "--scans=3")
    assert canonical == spelled
    assert (canonical.table, canonical.quick, canonical.outputs, canonical.only, canonical.data_root,
            canonical.scans) == ("table3", True, Path("o"), ["a", "c"], "r", 3)
    assert parse("unimodal").quick is False and parse("unimodal").scans == 20  # the defaults
    assert parse("unimodal", "--quick", "false").quick is False


def test_paths_holding_an_equals_sign_stay_positional():
    args = parse("table3", "outputs/vgg/fold=0", "runs/fold=1/metrics.json", "scans=2")
    assert args.paths == ["outputs/vgg/fold=0", "runs/fold=1/metrics.json"] and args.scans == 2


@pytest.mark.parametrize("argv, message", [
    (["table4"], "table='table4': one of table3, unimodal"),
    (["table3", "qick=true"], "unexpected argument 'qick=true'"),
    (["table3", "--qick"], "unexpected argument '--qick'"),
    (["table3", "scans=many"], "scans='many': expected an integer"),
    (["table3", "only=a,d"], "only='d': one of a, b, c"),
    (["table3", "quick=maybe"], "quick='maybe': true or false"),
    (["table3", "--scans"], "--scans needs a value"),
    ([], "table is required"),
])
def test_bad_arguments_are_one_error_naming_the_key(argv, message):
    with pytest.raises(ConfigError) as err:
        parse(*argv)
    first, *usage = str(err.value).split("\n", 1)
    assert first == message  # a bad value: that line alone; a bad word: the usage below it
    grammar = message.startswith(("unexpected", "--", "table is"))
    assert usage[0].startswith("usage: python -m mpo_lightning.tool table") if grammar else usage == []


def test_help_prints_every_option_with_its_default(capsys):
    with pytest.raises(SystemExit) as exit_:
        parse("--help")
    out = capsys.readouterr().out
    assert exit_.value.code == 0
    assert "  scans              how many (default: 20)" in out
    assert "  only               some [a | b | c]" in out


def test_training_overrides_follow_the_double_dash():
    own, overrides = split_overrides(["table3", "quick=true", "--", "seed=1", "data.preset=tiny"])
    assert own == ["table3", "quick=true"] and overrides == ["seed=1", "data.preset=tiny"]
    assert split_overrides(["a=1"]) == (["a=1"], [])


def test_key_values_of_the_docstring_commands_keep_their_usage():
    args = parse_key_values(["ckpt=m.ckpt", "--out", "o.csv"], ("ckpt", "out"), {"batch_size": "16"},
                            "USAGE TEXT")
    assert args == {"ckpt": "m.ckpt", "out": "o.csv", "batch_size": "16"}
    for argv, first in ((["ckpt=m.ckpt"], "out= is required"), (["ckpt=m", "out="], "out= is required"),
                        (["ckpt=m", "out=o", "bach_size=2"], "unexpected argument 'bach_size=2'")):
        with pytest.raises(ConfigError) as err:
            parse_key_values(argv, ("ckpt", "out"), {"batch_size": "16"}, "USAGE TEXT")
        assert str(err.value) == f"{first}\nUSAGE TEXT"


@pytest.mark.parametrize("folder", ["runs/seed=0", "my runs/a,b", "it's", "plain/runs-1.2"])
def test_a_folder_reaches_the_config_as_it_is_named(folder, tmp_path):
    """``sim2real outputs=results/sim2real/seed=0`` composes (Hydra read the ``=`` as its own)."""
    from mpo_lightning.runs.config import compose_train
    from mpo_lightning.sim2real import train_overrides

    cfg = compose_train(train_overrides(tmp_path / folder, []))
    assert cfg.paths.output_root == str(tmp_path / folder)
    assert cfg.run_dir == f"{tmp_path / folder}/sim2real/vgg/depth/fold=0"
