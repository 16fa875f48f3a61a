"""``python -m reconstruct scene=DIR method=sfm|o|sfm+o|all inputs=pred|oracle views=N``.

See ``conf/reconstruct.yaml`` (groups ``sfm``, ``optim``: :mod:`reconstruct.config`); bad input ends with one error line naming the view or file.
"""
from __future__ import annotations

import sys

from foot.errors import cli_errors

from .config import OptimConfig, ReconConfig, SfmConfig, from_dict
from .views import InputError


def whole_number(key: str, value) -> int:
    """A command-line count: an integer >= 0 (None = 0); ValueError naming ``key`` otherwise."""
    if value is None:
        return 0
    if isinstance(value, bool) or not isinstance(value, (int, str)) or not str(value).strip().isdigit():
        raise ValueError(f"{key}: expected a whole number >= 0, got {value!r}")
    return int(value)


def _model_loader(path, scene):
    def load():
        from foot.model import default_model, load_model
        from foot.scene import scene_model_digest

        model = load_model(path) if path else default_model()
        want = scene_model_digest(scene)
        if want and want != model.digest:
            print(f"warning: {scene} was rendered with foot model {want}, but this run uses "
                  f"{model.digest}: TOCs may not match the template (pass model=FOLDER)",
                  file=sys.stderr)
        return model
    return load


def recon_config(c: dict) -> ReconConfig:
    """The :class:`ReconConfig` of a resolved config (ValueError naming a bad key)."""
    whole_number("views", c["views"])
    return ReconConfig(sfm=from_dict(SfmConfig, c.get("sfm")), optim=from_dict(OptimConfig, c.get("optim")),
                       seed=whole_number("seed", c["seed"]))


def task(c: dict) -> None:
    """Reconstruct the scene of a resolved config; bad input -> one error line."""
    from .run import reconstruct_scene

    with cli_errors(InputError, KeyError):
        rc = recon_config(c)
        written = reconstruct_scene(c["scene"], str(c["method"]), str(c["inputs"]),
                                    whole_number("views", c["views"]), rc,
                                    _model_loader(c.get("model"), c["scene"]))
    for name, path in written.items():
        print(f"{name}: {path}")


def main() -> None:
    """``conf/reconstruct.yaml`` over the dataclass defaults of its sfm and optim groups."""
    from foot.config import hydra_main, to_dict

    hydra_main("reconstruct", {"sfm": to_dict(SfmConfig()), "optim": to_dict(OptimConfig())}, task,
               check=recon_config)


if __name__ == "__main__":
    main()
