# `make demo` = python -m pipeline.demo. Every key and its default is pipeline/demo_config.py's
# (DemoConfig and its groups data, train, scene, recon, report, documented there;
# `python -m pipeline.demo --help`); this file holds only what the demo sets differently
# (nothing, today). Override any key on the command line:
#   python -m pipeline.demo out=/tmp/demo scene.views=5 scene.width=240 scene.height=320
#   python -m pipeline.demo train.from_scratch=true       (= make demo-train: render and train first)
# Each stage is skipped when its stamp (OUT/stamps/STAGE.json) matches its settings and
# its outputs are intact; changing a group redoes that stage and the stages after it.
{}
