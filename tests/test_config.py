"""foot.config: the one dict -> frozen dataclass builder of every package's configs."""
from dataclasses import dataclass, field
from typing import Optional

import pytest

from foot.config import from_dict, to_dict


@dataclass(frozen=True)
class Inner:
    size: int = 8
    ratio: float = 0.5
    flag: bool = False

    def validate(self) -> None:
        if self.size < 1:
            raise ValueError(f"size must be >= 1, got {self.size}")


@dataclass(frozen=True)
class Outer:
    name: str
    inner: Inner = field(default_factory=Inner)
    pair: tuple = (1, 2)
    budget: Optional[float] = None


def test_nested_tuples_and_numbers():
    o = from_dict(Outer, {"name": "x", "inner": {"size": "16", "ratio": 1}, "pair": [3, 4], "budget": 10})
    assert o == Outer("x", Inner(16, 1.0), (3, 4), 10.0)
    assert isinstance(o.inner.ratio, float) and isinstance(o.budget, float)
    assert to_dict(o) == {"name": "x", "inner": {"size": 16, "ratio": 1.0, "flag": False}, "pair": [3, 4],
                          "budget": 10.0}
    assert from_dict(Outer, to_dict(o)) == o


@pytest.mark.parametrize("d, match", [({"name": "x", "inner": {"size": "abc"}}, "size: expected an integer, got 'abc'"),
                                      ({"name": "x", "inner": {"size": 2.5}}, "size: expected an integer"),
                                      ({"name": "x", "inner": {"flag": "yes"}}, "flag: expected true or false"),
                                      ({"name": "x", "budget": "soon"}, "budget: expected a number"),
                                      ({"name": "x", "inner": {"size": 0}}, "size must be >= 1"),
                                      ({"name": "x", "sizee": 3}, r"unknown Outer keys \['sizee'\]")])
def test_bad_values_name_the_key(d, match):
    with pytest.raises(ValueError, match=match):
        from_dict(Outer, d)


def test_every_package_builds_its_configs_with_it():
    import reconstruct.config as rc
    import synth.config as sc
    import train.config as tc
    assert from_dict(tc.TrainConfig, {"steps": "12"}).steps == 12
    assert from_dict(rc.ReconConfig, {"sfm": {"poisson_depth": 7}}).sfm.poisson_depth == 7
    with pytest.raises(ValueError, match="too small"):
        from_dict(sc.RenderSettings, {"width": 4})      # the dataclass's validate() runs
    assert not hasattr(tc, "_build") and not hasattr(sc, "from_mapping")


def _leaves(d, prefix=""):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _leaves(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


def yaml_violations(doc: dict, defaults: dict) -> tuple[list, list]:
    """``(missing, repeated)`` keys of a command's YAML ``doc`` (less hydra's own ``defaults:``
    and ``hydra:``) against its dataclass ``defaults`` (``to_dict`` of the config):

    * missing: a (dotted) key that is not a key of the dataclass: its default would live in
      the YAML only;
    * repeated: a key whose value equals the dataclass default (``1`` and ``1.0`` are equal,
      lists compare by items): a second copy of the default.

    Whatever else the YAML sets is a preset's override (a value the preset sets differently
    from the dataclass), which is what a command's YAML may hold besides hydra's settings."""
    flat = dict(_leaves(defaults))
    leaves = list(_leaves({k: v for k, v in doc.items() if k not in ("defaults", "hydra")}))
    return [k for k, _ in leaves if k not in flat], [k for k, v in leaves if k in flat and flat[k] == v]


COMMANDS = ["train", "predict", "dataset", "scene", "reconstruct", "reconstruct_eval"]


@pytest.mark.parametrize("name", COMMANDS)
def test_yaml_holds_no_default_and_composes_into_the_dataclass(name):
    """The dataclasses are the one source of defaults: conf/NAME.yaml holds hydra's settings
    and preset overrides only (:func:`yaml_violations`: no key the dataclass lacks, none that
    repeats its default), and the YAML composed over the defaults builds the command's
    dataclass with exactly the defaults and the YAML's overrides."""
    from omegaconf import OmegaConf

    from foot.config_hydra import CONF_DIR, compose
    from foot.config import from_dict, to_dict
    from tests.helpers.commands import command_config

    cls = command_config(name)
    defaults = to_dict(cls())
    doc = OmegaConf.to_container(OmegaConf.load(CONF_DIR / f"{name}.yaml"))
    assert f"{name}_defaults" in doc["defaults"]
    missing, repeated = yaml_violations(doc, defaults)
    assert not missing, f"conf/{name}.yaml sets keys {cls.__name__} lacks (their default lives in YAML only): {missing}"
    assert not repeated, f"conf/{name}.yaml repeats {cls.__name__} defaults: {repeated}"
    built = from_dict(cls, compose(name, defaults))
    overrides = dict(_leaves({k: v for k, v in doc.items() if k not in ("defaults", "hydra")}))
    assert dict(_leaves(to_dict(built))) == {**dict(_leaves(defaults)), **overrides}


def test_the_rule_refuses_a_yaml_only_default_and_a_repeat():
    from foot.config import to_dict

    defaults = to_dict(Outer("x"))
    doc = {"defaults": ["x_defaults"], "hydra": {"run": {"dir": "."}},
           "pair": [1, 2], "budget": 3.0, "inner": {"size": 8.0, "flag": True, "extra": 1}, "other": None}
    assert yaml_violations(doc, defaults) == (["inner.extra", "other"], ["pair", "inner.size"])


@pytest.mark.parametrize("name", COMMANDS)
def test_the_help_of_every_hydra_command_lists_every_key_with_its_default_and_doc(name):
    """``--help`` (foot.config_hydra.hydra_help) lists each key as ``key=default`` with the field's
    documentation under it; the stage commands' dataclasses document every key."""
    import textwrap

    from hydra.core.config_store import ConfigStore

    from foot.config import _flat, _typed, field_docs, to_dict
    from foot.config_hydra import hydra_help
    from tests.helpers.commands import command_config

    cls = command_config(name)
    ConfigStore.instance().store(name=f"{name}_defaults", node=to_dict(cls()))
    docs = field_docs(cls)
    text = hydra_help(name, [], docs)
    assert "$CONFIG" not in text
    for key, value in _flat(to_dict(cls())).items():
        assert f"\n  {key}={_typed(value)}\n" in text + "\n", key
        if key in docs:
            assert textwrap.wrap(" ".join(docs[key].split()), 96, initial_indent=" " * 6)[0] in text, key
    if name != "train":  # TrainConfig documents its keys in its class docstring
        assert set(_flat(to_dict(cls()))) <= set(docs), f"undocumented keys of {cls.__name__}"
    key = "batch_size" if name == "predict" else "seed"  # the arguments given show in the listing
    assert f"\n  {key}=5\n" in hydra_help(name, [f"{key}=5"], docs)


def test_each_config_class_name_is_one_class():
    """No two config dataclasses of the packages share a name (train's optimiser is
    OptimizerConfig, FOCUS-O's fit reconstruct's OptimConfig)."""
    import dataclasses
    import importlib

    seen: dict = {}
    for mod in ("foot.geometry.metrics", "synth.config", "train.config", "reconstruct.config", "reconstruct.eval",
                "reconstruct.poses", "pipeline.demo_config", "pipeline.photos"):
        m = importlib.import_module(mod)
        for name, obj in vars(m).items():
            if isinstance(obj, type) and dataclasses.is_dataclass(obj) and obj.__module__ == mod:
                seen.setdefault(name, set()).add(mod)
    assert not {n: sorted(m) for n, m in seen.items() if len(m) > 1}


def test_demo_yaml_repeats_no_default_and_the_help_lists_every_key(capsys):
    from omegaconf import OmegaConf

    from foot.config_hydra import CONF_DIR
    from foot.config import to_dict
    from pipeline.demo import main
    from pipeline.demo_config import DemoConfig

    doc = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "demo.yaml")) or {}
    flat = dict(_leaves(to_dict(DemoConfig())))
    assert yaml_violations(doc, to_dict(DemoConfig())) == ([], [])
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert all(f"{k}=" in out for k in flat)


def test_cli_args_are_the_keys_named_then_what_differs_and_read_back():
    from foot.config import cli_args, from_cli

    c = Cli(n=7, names=("x", "4 best"), inner=Inner(flag=True))
    assert cli_args(c) == ["n=7", "names=[x,\"4 best\"]", "inner.flag=true"]
    assert cli_args(c, ("out", "n")) == ["out=outputs/x", "n=7", "names=[x,\"4 best\"]", "inner.flag=true"]
    assert cli_args(Cli()) == []
    assert from_cli(Cli, cli_args(c), "usage") == c
    with pytest.raises(ValueError, match="no keys"):
        cli_args(c, ("bogus",))


def test_a_nested_group_keeps_the_defaults_of_its_field():
    """A group given in part keeps its field's default values, not its class's."""
    from reconstruct.poses.config import PoseConfig

    match = from_dict(PoseConfig, {"match": {"erode": 2}}).match
    assert (match.erode, match.n_samples, match.visibility_cos) == (2, 1500, -1.0)


@dataclass(frozen=True)
class Cli:
    """A command's settings."""

    n: int = 4
    """Samples to draw."""
    out: str = "outputs/x"
    """Where the results go (a folder)."""
    names: tuple = ("a", "4 best")
    inner: Inner = field(default_factory=Inner)


def test_from_cli_reads_key_value_over_the_defaults():
    from foot.config import from_cli

    assert from_cli(Cli, [], "usage") == Cli()
    c = from_cli(Cli, ["n=7", "out=123", "names=[x,y]", "inner.flag=true"], "usage")
    assert c == Cli(7, "123", ("x", "y"), Inner(flag=True))     # a number given to a str field is text
    assert from_cli(Cli, ["n=9"], "usage", base={"n": 5, "out": "o"}) == Cli(9, "o")
    assert from_cli(Cli, ["names=only"], "usage").names == ("only",)    # one value for a list key


@pytest.mark.parametrize("argv, match", [(["nn=3"], r"^unknown key 'nn' in 'nn=3' \(--help lists the keys\)$"),
                                         (["inner.sizee=3"], r"^unknown key 'inner.sizee' in 'inner.sizee=3'"),
                                         (["n"], r"must be key=value, got \['n'\]"),
                                         (["n=abc"], "n: expected an integer, got 'abc'"),
                                         (["names=[a,"], "malformed argument"),
                                         (["out=[a,b]"], r"out: expected one str value, got a list \['a', 'b'\]"),
                                         (["inner.size=0"], "size must be >= 1")])
def test_from_cli_refuses_a_bad_argument_in_one_line_naming_it(argv, match):
    from foot.config import from_cli

    with pytest.raises(ValueError, match=match) as e:
        from_cli(Cli, argv, "usage")
    assert "\n" not in str(e.value)


def test_from_cli_help_lists_every_key_with_its_default_and_documentation(capsys):
    from foot.config import field_docs, from_cli

    with pytest.raises(SystemExit) as e:
        from_cli(Cli, ["--help"], "usage: python -m x [key=value ...]")
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: python -m x")
    for line in ("  n=4", "      Samples to draw.", "  out=outputs/x", '  names=[a,"4 best"]',
                 "  inner.size=8", "  inner.flag=false"):
        assert line + "\n" in out + "\n", line
    from reconstruct.config import SfmConfig
    docs = field_docs(SfmConfig)
    assert docs["match.n_samples"].startswith("P: pixels sampled per view")
