"""``python -m reconstruct scene=DIR method=sfm|o|sfm+o|all inputs=pred|oracle views=N``.

Every key and its default: :class:`reconstruct.config.ReconCommandConfig` (the run's
``ReconConfig``, groups ``sfm`` and ``optim``, and what to reconstruct; ``--help`` lists
them); ``conf/reconstruct.yaml`` holds hydra's settings. Bad input ends with one error line
naming the view or file.

A shim: ``--help`` and the checks of the keys need only :mod:`reconstruct.config`; the work
(:mod:`reconstruct.run`: trimesh, scipy, FIND) is imported once they pass.
"""
from __future__ import annotations

from foot.config_hydra import hydra_main
from foot.errors import cli_errors

from .config import ReconCommandConfig, ReconConfig, from_dict


def whole_number(key: str, value) -> int:
    """A command-line count: an integer >= 0 (None = 0); ValueError naming ``key`` otherwise."""
    if value is None:
        return 0
    if isinstance(value, bool) or not isinstance(value, (int, str)) or not str(value).strip().isdigit():
        raise ValueError(f"{key}: expected a whole number >= 0, got {value!r}")
    return int(value)


def command_config(c: dict) -> ReconCommandConfig:
    """The :class:`ReconCommandConfig` of a resolved config (ValueError naming a bad key)."""
    whole_number("views", c.get("views"))
    whole_number("seed", c.get("seed"))
    return from_dict(ReconCommandConfig, c)


def recon_config(c: dict) -> ReconConfig:
    """The :class:`ReconConfig` of a resolved config (ValueError naming a bad key)."""
    return command_config(c).recon_config()


def task(c: dict) -> None:
    """Reconstruct the scene of a resolved config; bad input (reconstruct.views.InputError is a
    ValueError) -> one error line."""
    from .run import model_loader, reconstruct_scene  # noqa: PLC0415  (dispatch, after the keys are checked: trimesh, scipy, FIND, +0.6 s on --help)

    with cli_errors(KeyError):
        cc = command_config(c)
        written = reconstruct_scene(cc.scene, str(cc.method), str(cc.inputs), whole_number("views", cc.views),
                                    cc.recon_config(), model_loader(cc.model, cc.scene))
    for name, path in written.items():
        print(f"{name}: {path}")


def main() -> None:
    """``conf/reconstruct.yaml`` (hydra's settings) over :class:`ReconCommandConfig`."""
    hydra_main("reconstruct", ReconCommandConfig, task, check=command_config)


if __name__ == "__main__":
    main()
