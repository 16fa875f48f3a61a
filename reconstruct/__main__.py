"""``python -m reconstruct scene=DIR method=sfm|o|sfm+o|all inputs=pred|oracle views=N``.

See ``conf/reconstruct.yaml``; bad input ends with one error line naming the view or file.
"""
from __future__ import annotations

import sys

import hydra
from omegaconf import DictConfig, OmegaConf

from .config import OptimConfig, ReconConfig, SfmConfig, from_dict
from .views import InputError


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


@hydra.main(config_path="../conf", config_name="reconstruct", version_base=None)
def main(cfg: DictConfig) -> None:
    from .run import reconstruct_scene

    c = OmegaConf.to_container(cfg, resolve=True)
    try:
        rc = ReconConfig(sfm=from_dict(SfmConfig, c.get("sfm")),
                         optim=from_dict(OptimConfig, c.get("optim")), seed=int(c["seed"]))
        written = reconstruct_scene(c["scene"], str(c["method"]), str(c["inputs"]),
                                    int(c["views"] or 0), rc,
                                    _model_loader(c.get("model"), c["scene"]))
    except (InputError, ValueError, FileNotFoundError, KeyError) as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    for name, path in written.items():
        print(f"{name}: {path}")


if __name__ == "__main__":
    main()
