"""``python -m train.predict``: images -> prediction EXRs (mask prob, TOC, TOC std, normal, unc).

    python -m train.predict scene=DIR                      # DIR/rgb/*.png -> DIR/pred/NAME.exr
    python -m train.predict images=DIR out=DIR             # phone photos DIR/*.jpg|png -> OUT/NAME.exr
    python -m train.predict ckpt=PATH video=FILE out=DIR   # frames via ffmpeg (when installed)

Without ``ckpt=`` the shipped checkpoint ``models/foot_predictor.ckpt`` is used.

Each image (any size) is resized so that its long side is ``long_side`` (default: the
training long side), padded (zeros, bottom/right) to a multiple of the network's stride,
predicted in batches, cropped and resized back to the image size. EXR channels (see
foot.io.exr): ``mask`` probability, ``toc`` (0 where mask < ``threshold``), ``toc_std``,
``normal`` (unit, OpenCV camera frame; 0 off the foot), ``normal_unc`` (expected angular
error, degrees), all floats, and with a footedness head ``left`` (the per-pixel probability
of a left foot; ``predict.json`` gives each image's ``left_prob``, pooled over the mask).
By default each image is predicted at the four quarter turns and the surest turn is kept
(``turns=4 turn_mode=best``; ``turn_mode=fuse`` fuses them per pixel by the predicted
uncertainty, ``turns=1`` predicts the image as it is; train.turns). PNG previews go to ``OUT/previews/NAME.png``; the settings and
checkpoint facts to ``OUT/predict.json``. A checkpoint trained on foot crops
(``aug.foot_crop_p > 0``) gets a second pass on the crop around the first pass's mask, at
the training size (train.refine; ``refine=false`` turns it off).

This module is the command's shim: ``--help`` and the checks of the keys need only
:class:`train.config.PredictConfig`; the work (:mod:`train.inference`, torch) is imported once
they pass.
"""
from __future__ import annotations

from foot.config import from_dict
from foot.config_hydra import hydra_main
from foot.errors import cli_errors
from train.config import PredictConfig


def task(config: dict) -> None:
    """Predict the inputs of a resolved hydra config (:func:`train.inference.run_predict`);
    errors -> one line on stderr, exit code 2."""
    from train.inference import run_predict  # noqa: PLC0415  (dispatch, after the keys are checked: torch, +2.5 s on --help)

    with cli_errors():
        run_predict(from_dict(PredictConfig, config))


def main() -> None:
    """Hydra entry point (defaults: :class:`train.config.PredictConfig`; ``conf/predict.yaml``: hydra's
    settings)."""
    hydra_main("predict", PredictConfig, task, check=lambda c: from_dict(PredictConfig, c))


if __name__ == "__main__":
    main()
