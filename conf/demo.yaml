# `make demo` = python -m pipeline.demo. Every key and its default is pipeline/demo_config.py's
# (DemoConfig, documented there; `python -m pipeline.demo --help`): its own keys and the
# stages' own configs as its groups (data: DatasetConfig, train: TrainConfig, scene:
# SceneConfig, predict: PredictConfig, recon: ReconCommandConfig) with the demo's sizes as
# their defaults, and report. This file holds only what a preset sets differently (nothing,
# today). Override any key on the command line:
#   python -m pipeline.demo out=/tmp/demo scene.views=5 scene.width=240 scene.height=320
#   python -m pipeline.demo from_scratch=true       (= make demo-train: render and train first)
# Each stage is skipped when its stamp (OUT/stamps/STAGE.json) matches its settings and
# its outputs are intact; changing a stage's key redoes that stage and the stages after it.
{}
