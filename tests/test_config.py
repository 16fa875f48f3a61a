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


@pytest.mark.parametrize("name", ["train", "predict", "dataset", "scene", "reconstruct"])
def test_yaml_repeats_no_dataclass_default_and_composes(name):
    """The dataclasses are the one source of defaults: a command's YAML only holds what it
    sets differently, and YAML + defaults build the command's dataclasses."""
    from omegaconf import OmegaConf

    from foot.config import CONF_DIR, compose, from_dict, to_dict
    from reconstruct.config import OptimConfig, SfmConfig
    from synth.config import cli_defaults
    from train.config import TrainConfig
    from train.predict import PredictConfig

    defaults = {"train": to_dict(TrainConfig()), "predict": to_dict(PredictConfig()),
                "dataset": cli_defaults(), "scene": cli_defaults(camera=False),
                "reconstruct": {"sfm": to_dict(SfmConfig()), "optim": to_dict(OptimConfig())}}[name]
    doc = OmegaConf.to_container(OmegaConf.load(CONF_DIR / f"{name}.yaml"))
    assert f"{name}_defaults" in doc.pop("defaults")
    doc.pop("hydra")
    flat = dict(_leaves(defaults))
    repeated = [k for k, v in _leaves(doc) if k in flat and flat[k] == v]
    assert not repeated, f"conf/{name}.yaml repeats dataclass defaults: {repeated}"
    composed = compose(name, defaults)
    if name in ("train", "predict"):
        cls = {"train": TrainConfig, "predict": PredictConfig}[name]
        assert from_dict(cls, composed) == cls()
    assert set(flat) <= set(dict(_leaves(composed)))


def test_demo_yaml_repeats_no_default_and_the_help_lists_every_key(capsys):
    from omegaconf import OmegaConf

    from foot.config import CONF_DIR, to_dict
    from pipeline.demo import main
    from pipeline.demo_config import DemoConfig

    doc = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "demo.yaml")) or {}
    flat = dict(_leaves(to_dict(DemoConfig())))
    assert not [k for k, v in _leaves(doc) if k in flat and flat[k] == v]
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert all(f"{k}=" in out for k in flat)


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
